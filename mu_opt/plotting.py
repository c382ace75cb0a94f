"""Figures from analysis results: step responses, μ versus frequency, loop-shape magnitudes.

Every function takes a result object and an optional matplotlib ``Axes`` and returns the list of artists it
drew (python-control's ``*_response`` / ``*_plot`` split). matplotlib is imported inside the functions, never
at package import; without ``ax`` a new ``matplotlib.figure.Figure`` is made (no pyplot global state), reachable
as ``artists[0].axes.figure``. The step responses here are those of ``FeedbackLoop`` (u = K(r − y)); for a
generalized plant the controller is u = K·y on its measurements, see ``mu_opt.design_plots``.
"""

from __future__ import annotations

import numpy as np

from .exceptions import DimensionError

__all__ = ["new_axes", "plot_loop_magnitudes", "plot_mu", "plot_step_analysis"]


def new_axes(figsize: tuple[float, float] = (6.4, 4.0)):
    """A fresh ``Axes`` on a new ``matplotlib.figure.Figure`` (not registered with pyplot)."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=figsize, layout="constrained")
    return figure.add_subplot()


def plot_step_analysis(step, ax=None, channel: tuple[int, int] = (0, 0), title: str | None = None,
                       reference: float | None = 1.0, label: str = "nominal") -> list:
    """Plot the step responses of a ``StepAnalysis``: nominal (bold), perturbed samples (thin), reference.

    Parameters
    ----------
    step : StepAnalysis
    ax : matplotlib Axes, optional
    channel : (int, int)
        (output i, reference j) to plot.
    title : str, optional
    reference : float or None
        Draw the commanded value as a dashed line (``None``: no line).
    label : str
        Legend label of the nominal response.

    Returns
    -------
    list of matplotlib artists
        The nominal line first, then the sample lines, the reference line and the steady-state marker.
    """
    i, j = channel
    n = step.nominal.shape[1]
    if not (0 <= i < n and 0 <= j < step.nominal.shape[2]):
        raise DimensionError(f"channel must index a {n}×{step.nominal.shape[2]} response, found {channel}")
    ax = new_axes() if ax is None else ax
    artists = list(ax.plot(step.t, step.nominal[:, i, j], color="C0", lw=2, label=label))
    for k in range(step.samples.shape[0]):
        if step.sample_stable[k]:
            artists += ax.plot(step.t, step.samples[k, :, i, j], color="0.6", lw=0.7,
                               label="perturbed plants" if k == 0 else None)
    if reference is not None:
        artists.append(ax.axhline(reference, color="k", ls="--", lw=1, label="reference"))
    final = step.dc_gain[i, j]
    if np.isfinite(final):
        artists.append(ax.axhline(final, color="C3", ls=":", lw=1, label=f"steady state {final:.3g}"))
    ax.set_xlabel("time")
    ax.set_ylabel(f"y{i + 1}")
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return artists


def plot_mu(analysis, ax=None, title: str | None = None, label: str = "") -> list:
    """Plot μ_RP, μ_RS and σ̄ of the performance channel of a ``ControllerAnalysis`` against frequency.

    Returns
    -------
    list of matplotlib artists
        RP upper bound, RS upper bound, NP, the unit line (and RP lower bound when it differs).
    """
    ax = new_axes() if ax is None else ax
    w = analysis.omega
    suffix = f" {label}" if label else ""
    artists = list(ax.semilogx(w, analysis.robust_performance_upper, lw=2, label=f"μ RP{suffix}"))
    if not np.allclose(analysis.robust_performance_lower, analysis.robust_performance_upper, rtol=1e-6):
        artists += ax.semilogx(w, analysis.robust_performance_lower, lw=1, ls="--",
                               label=f"μ RP lower{suffix}")
    artists += ax.semilogx(w, analysis.robust_stability_upper, lw=1.5, label=f"μ RS{suffix}")
    artists += ax.semilogx(w, analysis.nominal_performance, lw=1.5, ls="-.", label=f"NP σ̄{suffix}")
    artists.append(ax.axhline(1.0, color="k", lw=0.8, ls=":"))
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("μ / σ̄")
    if title:
        ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return artists


def plot_loop_magnitudes(mags, ax=None, title: str | None = None) -> list:
    """Bode magnitudes (largest singular values) of S, T and K from a ``LoopMagnitudes``.

    Returns
    -------
    list of matplotlib artists
        Lines of σ̄(S), σ̄(T), σ̄(K).
    """
    ax = new_axes() if ax is None else ax
    artists = []
    for data, name in ((mags.sensitivity, "S"), (mags.complementary_sensitivity, "T"), (mags.controller, "K")):
        artists += ax.loglog(mags.omega, data[:, 0], label=f"σ̄({name})")
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("magnitude")
    if title:
        ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return artists
