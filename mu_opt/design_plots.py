"""Figures of a μ-synthesis design (``musyn`` results): μ per iteration, D-scale fits, steps, controller Bode.

Each ``plot_*`` function takes a ``MusynResult`` or a design read back by ``load_design`` (a ``LoadedDesign``,
whose iterations come from the saved ``history_*`` arrays) and an optional matplotlib ``Axes``, and returns
what it drew; ``write_design_figures`` saves all of them as PNG files. matplotlib is imported inside the
functions (figures are built with ``matplotlib.figure.Figure``, so no GUI backend or global pyplot state is
touched). The μ-per-iteration figure is the analog of Figs. 3–4 of the 3-RRR paper.

Sign convention: the controller closes the generalized plant's last channels as u = K·y, y the measurements
(python-control's ``lft``, no sign flip). The sign of the loop is therefore the plant's: with error feedback
(y = r − G u) K acts as u = K(r − y); with output feedback (y = G u + noise) the negative sign is inside K.
``measurement_sign`` reads it from the problem, and the step responses close the loop accordingly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = [
    "measurement_sign",
    "nominal_plant",
    "plot_controller_bode",
    "plot_dscale_fits",
    "plot_mu_iterations",
    "plot_step_responses",
    "reference_to_output",
    "step_time_span",
    "write_design_figures",
]


def _axes(ax, ncols=1, nrows=1, size=(6.4, 4.2)):
    if ax is not None:
        axes = np.atleast_1d(np.asarray(ax, dtype=object)).ravel()
        return axes[0].figure, axes
    from matplotlib.figure import Figure

    fig = Figure(figsize=(size[0] * ncols ** 0.6, size[1] * nrows ** 0.8), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    return fig, axes


def plot_mu_iterations(result, ax=None):
    """μ upper bound versus frequency for every iteration, plus the final analysis (upper and lower).

    For a design made by a problem's design function (no history of its own) the iterations of its
    sub-designs (``diagnostics["components"]``, e.g. one per axis) are drawn, labelled by component. For a
    loaded design the iterations are the saved ``history_mu_upper`` rows on ``synthesis_omega``.

    Returns
    -------
    list of matplotlib.lines.Line2D
    """
    _fig, (ax,) = _axes(ax)
    lines = []
    for prefix, part in _parts(result):
        for iteration, omega, upper, peak, best in _iteration_curves(part):
            lines += ax.semilogx(omega, upper, "-" if best else ":",
                                 label=f"{prefix}iteration {iteration + 1}: peak {peak:.3f}")
    lines += ax.semilogx(result.omega, result.mu_upper, "k-", lw=1.5,
                         label=f"final upper bound ({result.peak_mu_upper:.3f})")
    lines += ax.semilogx(result.omega, result.mu_lower, "k--", lw=1.0,
                         label=f"final lower bound ({result.peak_mu_lower:.3f})")
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("μ")
    ax.set_title("μ per D-K iteration")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    return lines


def _is_loaded(result) -> bool:
    """A design read by ``load_design``: its history holds summaries (dicts), its curves are in ``arrays``."""
    return hasattr(result, "arrays") and hasattr(result, "metadata")


def _best_iteration(result) -> int:
    return int(result.metadata.get("best_iteration", -1)) if _is_loaded(result) else int(result.best_iteration)


def _iteration_curves(result) -> list:
    """(iteration, omega, μ upper, peak, is best) per iteration with a μ curve; from records or saved arrays."""
    best = _best_iteration(result)
    if not _is_loaded(result):
        return [(r.iteration, np.asarray(r.omega), np.asarray(r.mu_upper), r.peak_mu_upper, r.iteration == best)
                for r in result.history if not np.all(np.isnan(r.mu_upper))]
    grid, table = result.arrays.get("synthesis_omega"), result.arrays.get("history_mu_upper")
    if grid is None or table is None:
        return []
    curves = []
    for i, (summary, row) in enumerate(zip(result.history, table)):
        keep = np.isfinite(row)
        if keep.any():
            iteration = int(summary.get("iteration", i))
            peak = summary.get("peak_mu_upper")
            curves.append((iteration, grid[keep], row[keep], float(np.max(row[keep]) if peak is None else peak),
                           iteration == best))
    return curves


def plot_dscale_fits(result, ax=None):
    """Per-frequency D magnitudes of the best iteration (markers) and the fitted rational D-scales (lines).

    The last (performance) block is the normalization (D = 1) and is not drawn. For a design function's
    design the best iteration of each distinct sub-design is drawn. A loaded design keeps no per-iteration
    D-step data: its markers are the D scalings of the saved final analysis (``final_D_left``), its lines the
    saved fitted D-scales.

    Returns
    -------
    list of matplotlib.lines.Line2D
    """
    _fig, (ax,) = _axes(ax)
    lines, titles = [], []
    for prefix, part in _parts(result):
        data = _dscale_data(part)
        if data is not None:
            lines += _draw_dscales(ax, part.blocks, data, prefix)
            titles.append(f"{prefix}{data[3]}")
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("|D|")
    ax.set_title("D-scales of " + (", ".join(titles) if titles else "no iteration"), fontsize="medium")
    ax.grid(True, which="both", alpha=0.3)
    if lines:
        ax.legend(fontsize="small")
    return lines


def _parts(result):
    """(label prefix, design) pairs: the result itself, or its distinct components when it has no history."""
    if result.history or _is_loaded(result):
        return [("", result)]
    seen, out = set(), []
    for name, part in dict(result.diagnostics.get("components", {})).items():
        if id(part) not in seen:
            seen.add(id(part))
            out.append((f"{name}: ", part))
    return out


def _dscale_data(result):
    """(omega, per-block D magnitudes, fitted DScalings or None, title, marker label), or None without data."""
    if not _is_loaded(result):
        if not result.history:
            return None
        record = result.best
        magnitudes = [_largest_singular(np.asarray(d)) for d in record.block_scalings[:-1]]
        return np.asarray(record.omega), magnitudes, record.next_scalings, f"iteration {record.iteration + 1}", \
            "D-step"
    D = result.arrays.get("final_D_left")
    if D is None and result.scalings is None:
        return None
    magnitudes = [] if D is None else [_largest_singular(D[:, rs, rs]) for rs in result.blocks.row_slices[:-1]]
    return np.asarray(result.omega), magnitudes, result.scalings, "the saved design", "final analysis"


def _largest_singular(data):
    return np.linalg.svd(data, compute_uv=False)[:, 0] if data.ndim == 3 else np.abs(data)


def _draw_dscales(ax, blocks, data, prefix):
    from .frequency import frequency_response

    omega, magnitudes, scalings, _title, marker_label = data
    lines = []
    dense = np.logspace(np.log10(omega[0]), np.log10(omega[-1]), 400)
    fitted = None if scalings is None else frequency_response(scalings.left, dense)
    for i, rs in enumerate(blocks.row_slices[:-1]):
        color = None
        if i < len(magnitudes):
            lines += ax.loglog(omega, magnitudes[i], "o", ms=3, label=f"{prefix}block {i + 1}: {marker_label}")
            color = lines[-1].get_color()
        if fitted is not None:
            fit_mag = np.linalg.svd(fitted[:, rs, rs], compute_uv=False)[:, 0]
            order = scalings.orders[i] if i < len(scalings.orders) else "?"
            lines += ax.loglog(dense, fit_mag, "-", color=color, label=f"{prefix}block {i + 1}: fit (order {order})")
    return lines


def _measurement_block(result):
    """P22: the plant from the controls u to the measurements y (the last channels of P)."""
    import control

    from .systems import statespace_data

    A, B, C, D = statespace_data(result.plant)
    ny, nu = result.n_meas, result.n_con
    return control.ss(A, B[:, -nu:], C[-ny:], D[-ny:, -nu:])


def _given_plant(problem):
    """The problem's nominal plant u → y (``metadata["nominal_plant"]``, ``"G"`` or the loop's plant), or None."""
    from .systems import as_statespace

    metadata = getattr(problem, "metadata", None) or {}
    for key in ("nominal_plant", "G"):
        if key in metadata:
            plant = metadata[key]
            return as_statespace(plant.nominal() if hasattr(plant, "nominal") else plant)
    if getattr(metadata.get("loop"), "plant", None) is not None:
        return as_statespace(metadata["loop"].plant)
    return None


def measurement_sign(result, problem=None) -> int:
    """The sign s of the measurement, y = s·G u + …: −1 for error feedback (y = r − G u), +1 for y = G u + n.

    Read from ``problem.metadata["measurement_sign"]`` when given, else from the problem's nominal plant G
    (``nominal_plant``, ``G`` or the loop's plant) compared with P22 on a grid; −1 without either (the step
    responses do not depend on it then, see ``nominal_plant``). The controller is always u = K·y.

    Raises
    ------
    ModelError
        For a ``measurement_sign`` other than ±1, or a nominal plant whose size differs from P22's.
    """
    import warnings

    from .exceptions import ModelError
    from .frequency import frequency_response

    metadata = getattr(problem, "metadata", None) or {}
    if "measurement_sign" in metadata:
        sign = metadata["measurement_sign"]
        if sign not in (-1, 1):
            raise ModelError(f"metadata['measurement_sign'] must be -1 or +1, found {sign!r}")
        return int(sign)
    G = _given_plant(problem)
    if G is None:
        return -1
    P22 = _measurement_block(result)
    if (G.noutputs, G.ninputs) != (P22.noutputs, P22.ninputs):
        raise ModelError(f"the problem's nominal plant is {G.noutputs}×{G.ninputs} but the measurement block P22 "
                         f"is {P22.noutputs}×{P22.ninputs}")
    omega = np.logspace(-3, 3, 31)
    g, p = frequency_response(G, omega), frequency_response(P22, omega)
    sign = 1 if np.real(np.vdot(g, p)) >= 0 else -1
    if np.linalg.norm(p - sign * g) > 1e-6 * max(np.linalg.norm(g), 1e-300):
        warnings.warn(f"P22 is not ±G (relative mismatch {np.linalg.norm(p - sign * g) / np.linalg.norm(g):.2g}); "
                      f"taking the measurement sign {sign:+d} from their correlation; set "
                      "metadata['measurement_sign'] to state it", RuntimeWarning, stacklevel=3)
    return sign


def nominal_plant(result, problem=None):
    """The nominal plant u → y used for step responses.

    The problem's ``metadata["nominal_plant"]`` (an ``UncertainSystem`` is taken at its nominal values; or
    ``"G"``, or the plant of ``metadata["loop"]``) when given; otherwise s·P22 with s = ``measurement_sign``
    (−P22 for the usual error feedback y = r − G u). The closed loop of ``plot_step_responses`` is the same
    for either sign when no plant is given; only the open-loop row changes sign.
    """
    G = _given_plant(problem)
    return G if G is not None else measurement_sign(result, problem) * _measurement_block(result)


def reference_to_output(G, K, measurement_sign: int = -1):
    """T = G K_e (I + G K_e)⁻¹, K_e = −s·K: reference to output of the loop u = K·y with y = s·G u + ….

    For error feedback (s = −1, y = r − G u) this is the unity-feedback T = GK(I + GK)⁻¹; for output
    feedback (s = +1, the negative sign inside K) the reference enters the measurement as y = G u − r.
    """
    import control

    if measurement_sign not in (-1, 1):
        from .exceptions import ModelError

        raise ModelError(f"measurement_sign must be -1 or +1, found {measurement_sign!r}")
    loop = G * (-measurement_sign * K)
    return control.feedback(loop, np.eye(loop.noutputs))


def plot_step_responses(result, problem=None, axes=None, t_final=None):
    """Unit step responses per channel: the plant alone (top row) and the closed loop (bottom row).

    The analog of the 3-RRR paper's Figs. 5–8 (before and after control). The controller is u = K·y (the
    measurements of P, no sign flip); the closed loop is ``reference_to_output(G, K, s)`` with the problem's
    ``measurement_sign`` s. Each row gets its own horizon, ``step_time_span`` (from its slowest pole), unless
    ``t_final`` is given.

    Returns
    -------
    list of matplotlib.lines.Line2D
    """
    import control

    G = nominal_plant(result, problem)
    n = min(G.noutputs, G.ninputs)
    _fig, axes = _axes(axes, ncols=n, nrows=2, size=(4.5, 3.0))
    T = reference_to_output(G, result.controller, measurement_sign(result, problem))
    lines = []
    for row, (sys, label) in enumerate(((G, "plant alone"), (T, "with controller"))):
        horizon = t_final if t_final is not None else step_time_span(sys)
        t = np.linspace(0.0, horizon, 2000)
        response = control.step_response(sys, T=t)
        for i in range(n):
            ax = axes[row * n + i]
            lines += ax.plot(t, _channel(response.outputs, i), "-" if row else "--", label=label)
            ax.set_title(f"{label}: step r{i + 1} → y{i + 1}", fontsize="medium")
            ax.set_xlabel("time")
            ax.grid(True, alpha=0.3)
    return lines


def _channel(outputs, i):
    outputs = np.asarray(outputs)
    if outputs.ndim == 1:
        return outputs
    if outputs.ndim == 2:
        return outputs[i]
    return outputs[i, i]


def step_time_span(sys, settle: float = 2e-3, significance: float = 1e-3) -> float:
    """Time span in which a step response settles: ln(1/settle)/σ of the slowest significant pole.

    Each pole λ_i (modes A = V Λ V⁻¹) contributes ‖C v_i‖·|(V⁻¹B)_i| / |λ_i| to the step response; poles whose
    contribution is below ``significance`` times the largest (near-cancellations) are ignored. A significant
    pole with σ = −Re λ > 0 decays to ``settle`` of its size at ln(1/settle)/σ; an unstable one grows by e⁵ at
    5/Re λ. Without such a pole (static or integrating) the span is 8/bandwidth. Clipped to [1e-3, 1e5].
    """
    from .systems import statespace_data

    A, B, C, _D = statespace_data(sys)
    if A.shape[0] == 0:
        return _bandwidth_span(sys)
    poles, V = np.linalg.eig(A)
    left = np.linalg.solve(V, B.astype(complex))
    size = np.linalg.norm(C @ V, axis=0) * np.linalg.norm(left, axis=1)
    tolerance = 1e-9 * max(1.0, float(np.max(np.abs(poles))))
    moving = np.abs(poles) > tolerance
    weight = np.where(moving, size / np.where(moving, np.abs(poles), 1.0), 0.0)
    significant = moving & (weight >= significance * max(float(np.max(weight)), 1e-300))
    unstable, decaying = significant & (poles.real > tolerance), significant & (poles.real < -tolerance)
    if unstable.any():
        span = 5.0 / float(np.max(poles.real[unstable]))
    elif decaying.any():
        span = np.log(1.0 / settle) / float(np.min(-poles.real[decaying]))
    else:
        return _bandwidth_span(sys)
    return float(np.clip(span, 1e-3, 1e5))


def _bandwidth_span(sys):
    """8 / (the lowest −3 dB frequency of the diagonal channels), clipped to [1e-2, 1e4]."""
    from .frequency import frequency_response

    omega = np.logspace(-6, 6, 600)
    H = np.abs(frequency_response(sys, omega))
    bandwidths = []
    for i in range(min(H.shape[1:])):
        mag = H[:, i, i]
        reference = mag[0]
        below = np.nonzero(mag < reference / np.sqrt(2.0))[0]
        if reference > 0 and below.size:
            bandwidths.append(omega[below[0]])
    if not bandwidths:
        return 20.0
    return float(np.clip(8.0 / min(bandwidths), 1e-2, 1e4))


def plot_controller_bode(result, axes=None):
    """Bode magnitude (every entry) and phase (diagonal entries) of the controller on the final grid.

    Returns
    -------
    list of matplotlib.lines.Line2D
    """
    from .frequency import frequency_response

    _fig, axes = _axes(axes, nrows=2, size=(6.4, 3.0))
    omega = np.asarray(result.omega)
    K = frequency_response(result.controller, omega)
    lines = []
    n_out, n_in = K.shape[1:]
    for i in range(n_out):
        for j in range(n_in):
            if n_out * n_in > 9 and i != j:
                continue
            lines += axes[0].loglog(omega, np.abs(K[:, i, j]), label=f"K[{i + 1},{j + 1}]")
            if i == j or n_out * n_in == 1:
                lines += axes[1].semilogx(omega, np.degrees(np.unwrap(np.angle(K[:, i, j]))), label=f"K[{i + 1},{j + 1}]")
    axes[0].set_ylabel("magnitude")
    axes[0].set_title(f"controller ({result.controller_order} states)")
    axes[1].set_ylabel("phase (deg)")
    axes[1].set_xlabel("frequency (rad/s)")
    for ax in axes[:2]:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
    return lines


def write_design_figures(result, folder, problem=None) -> list[Path]:
    """Save ``mu_iterations.png``, ``dscale_fits.png``, ``step_responses.png`` and ``controller_bode.png``.

    Returns
    -------
    list of Path
        The files written.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, draw in (("mu_iterations", lambda ax: plot_mu_iterations(result, ax)),
                       ("dscale_fits", lambda ax: plot_dscale_fits(result, ax))):
        fig, (ax,) = _axes(None)
        draw(ax)
        written.append(_save(fig, folder / f"{name}.png"))
    G = nominal_plant(result, problem)
    fig, axes = _axes(None, ncols=min(G.noutputs, G.ninputs), nrows=2, size=(4.5, 3.0))
    plot_step_responses(result, problem, axes=axes)
    written.append(_save(fig, folder / "step_responses.png"))
    fig, axes = _axes(None, nrows=2, size=(6.4, 3.0))
    plot_controller_bode(result, axes=axes)
    written.append(_save(fig, folder / "controller_bode.png"))
    return written


def _save(fig, path):
    fig.savefig(path, dpi=110)
    return path
