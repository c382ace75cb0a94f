"""μ bounds on a frequency grid, with adaptive refinement around the peak.

Closed loops are evaluated from P(jω) and K(jω) frequency by frequency (``frequency.closed_loop_response``),
never from a state-space realization of F_l(P, K), which is ill-conditioned at low frequency when a weight has
a near-integrator pole. The grid is refined geometrically around the largest upper bound until the peak and its
frequency are located to a relative ``rtol`` within the grid's range (a peak at an end of the grid is
located between that end and its neighbour; a bounded number of rounds); new points are warm-started from the
scalings of their nearest neighbour.

Discrete-time systems (python-control objects with a sampling time dt) are evaluated at z = exp(jω·dt) for
0 ≤ ω ≤ π/dt (``discrete_frequency_response``); a plant and its controller must share dt.
"""

from __future__ import annotations

import logging
import warnings

import numpy as np

from ..exceptions import DimensionError, ModelError, OptionsError
from ..frequency import (
    check_grid,
    closed_loop_response,
    default_grid,
    discrete_frequency_response,
    frequency_response,
    sample_time,
)
from ..interconnect import lft_lower_response
from ..options_base import check_keywords
from .bounds import MUSSV_SETTINGS, mussv
from .result import MuBounds, concatenate

__all__ = ["high_frequency_limit", "mu_sweep"]


def _discrete_grid(dt: float, *systems, n_points: int = 200) -> np.ndarray:
    """Log grid up to the Nyquist frequency π/dt, from 1e-2 times the slowest pole's equivalent s = log(z)/dt."""
    import control

    nyquist = np.pi / dt
    mags = []
    for sys in systems:
        poles = np.asarray(control.ss(sys).poles(), dtype=complex)
        poles = poles[np.abs(poles) > 0]
        mags.extend(np.abs(np.log(poles)) / dt)
    mags = [m for m in mags if m > 1e-4 * nyquist]
    lo = min(1e-2 * min(mags), 1e-3 * nyquist) if mags else 1e-3 * nyquist
    return np.logspace(np.log10(lo), np.log10(nyquist), n_points)

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())


def _evaluator(system, controller, n_meas, n_con):
    """(evaluate(ω) → response stack, dt or None)."""
    dt = sample_time(system)
    if controller is not None:
        if n_meas is None or n_con is None:
            raise DimensionError("a sweep with a controller needs n_meas and n_con")
        dt_k = sample_time(controller)
        if dt != dt_k:
            raise ModelError(f"plant and controller must both be continuous or share one sampling time; found "
                             f"dt = {dt} for the plant and {dt_k} for the controller (None = continuous)")
        if dt is not None:
            return (lambda w: lft_lower_response(discrete_frequency_response(system, w),
                                                 discrete_frequency_response(controller, w), n_meas, n_con)), dt
        return (lambda w: closed_loop_response(system, controller, w, n_meas, n_con)), None
    if dt is not None:
        return (lambda w: discrete_frequency_response(system, w)), dt
    return (lambda w: frequency_response(system, w)), None


def high_frequency_limit(system, controller=None, n_meas: int | None = None, n_con: int | None = None):
    """N(j∞) of a proper continuous-time system, or of F_l(P, K) for a plant P and controller K, as a
    one-matrix stack of shape (1, n_out, n_in): the feedthrough D (F_l(D_P, D_K) for a closed loop).

    Raises
    ------
    ModelError
        If I − D_P22 D_K is singular (the loop is not well posed at ω → ∞).
    """
    from ..systems import statespace_data

    D = np.asarray(statespace_data(system)[3], dtype=float)[None]
    if controller is None:
        return D
    DK = np.asarray(statespace_data(controller)[3], dtype=float)[None]
    return lft_lower_response(D, DK, n_meas, n_con)


def _bounds(M, blocks, n_jobs, warm_start=None, seed=0, **kw) -> MuBounds:
    n = M.shape[0]
    if n_jobs == 1 or n < 2 * abs(n_jobs):
        return mussv(M, blocks, warm_start=warm_start, rng=seed, **kw)
    from joblib import Parallel, delayed

    workers = abs(int(n_jobs)) if n_jobs > 0 else 2
    chunks = np.array_split(np.arange(n), workers)
    parts = Parallel(n_jobs=n_jobs)(
        delayed(mussv)(M[c], blocks, warm_start=None if warm_start is None else warm_start[c], rng=seed + i, **kw)
        for i, c in enumerate(chunks))
    return concatenate(list(parts))


def _with_omega(bounds: MuBounds, omega: np.ndarray) -> MuBounds:
    from dataclasses import replace

    return replace(bounds, omega=np.asarray(omega, dtype=float))


def _new_points(omega: np.ndarray, k: int) -> np.ndarray:
    """Geometric points between the peak and its neighbours, inside the grid's range."""
    fractions = np.array([0.25, 0.5, 0.75])
    pts = []
    w = omega[k]
    for nb in ([k - 1] if k > 0 else []) + ([k + 1] if k < omega.size - 1 else []):
        a, b = omega[nb], w
        if a <= 0 or b <= 0:
            pts.extend(a + fractions * (b - a))
        else:
            pts.extend(np.exp(np.log(a) + fractions * (np.log(b) - np.log(a))))
    pts = np.asarray(pts)
    return pts[~np.isin(pts, omega)]


def mu_sweep(system_or_response, blocks, omega=None, *, controller=None, n_meas: int | None = None,
             n_con: int | None = None, refine: bool = True, rtol: float = 1e-3, max_refinements: int = 10,
             n_jobs: int = 1, method: str = "auto", solver: str = "CLARABEL", lower: bool = True,
             rng: int = 0, infinity: bool = False, **options) -> MuBounds:
    """μ bounds of a system (or of F_l(P, K)) on a frequency grid, refined around the peak.

    Parameters
    ----------
    system_or_response : system or ndarray, shape (n_omega, Σc, Σr)
        A system N (python-control object or continuous-time (A, B, C, D)), a generalized plant P when
        ``controller`` is given, or a precomputed response on ``omega`` (then no refinement is possible).
        A discrete-time python-control system is evaluated at z = exp(jω·dt).
    blocks : BlockStructure or MATLAB block rows
    omega : array_like, shape (n_omega,), optional
        Frequencies in rad/s (at most π/dt for discrete-time systems). When omitted: for continuous time
        ``default_grid(..., characteristic=True, dc=True)`` of the system(s), i.e. the dense log grid plus
        ω = 0 (or the lowest frequency where all are finite) and every pole and zero magnitude however slow;
        for discrete time a log grid up to π/dt.
    controller : system, optional
        Controller K from y to u; the closed loop F_l(P, K) is formed from P(jω), K(jω) per frequency.
    n_meas, n_con : int, optional
        Measurement and control channel counts of P (needed with ``controller``).
    refine : bool
        Refine around the peak of the upper bound.
    rtol : float
        Relative tolerance on the peak value and on its frequency bracket.
    max_refinements : int
        Bound on refinement rounds (a warning says when it was reached before ``rtol``).
    n_jobs : int
        joblib workers (1 = serial); the fast method is already batched over frequencies.
    method, solver, lower : see ``mussv``
    rng : int
        Seed of the lower bound restarts.
    infinity : bool
        Also bound μ of the high-frequency limit N(j∞) (the feedthrough of N, or of F_l(P, K) from the
        feedthroughs of P and K), returned as the one-matrix ``MuBounds`` ``diagnostics["infinity"]`` (omega
        ``[inf]``); it is not merged into ``upper``/``peak_upper``, which stay those of the finite grid.
        Continuous-time systems only (ignored for a precomputed response and for discrete time).
    **options
        Passed to ``mussv`` (``fast_options``, ``lower_options``, ``solver_options``; any other keyword raises
        ``OptionsError``).

    Returns
    -------
    MuBounds
        With ``omega`` set (sorted, including refinement points); ``diagnostics["refinement"]`` records the
        rounds, the final bracket and whether ``rtol`` was met; ``diagnostics["dt"]`` the sampling time
        (None for continuous time).

    Raises
    ------
    DimensionError
        If a precomputed response does not match ``omega`` or a controller is given without channel counts.
    ModelError
        If a plant and its controller do not share continuous time or one sampling time, or ``omega`` is not
        finite, non-negative and strictly increasing.
    OptionsError
        If ``rtol`` or ``max_refinements`` is out of range or a keyword is unknown.
    ValueError
        If a discrete-time grid goes beyond the Nyquist frequency π/dt.

    Examples
    --------
    >>> import numpy as np, control
    >>> N = control.ss([[-1.0, 0.0], [0.0, -2.0]], np.eye(2), [[1.0, 1.0], [0.0, 1.0]], np.zeros((2, 2)))
    >>> r = mu_sweep(N, [[1, 1], [1, 1]], np.logspace(-2, 2, 50))
    >>> bool(r.peak_upper >= r.peak_lower > 0), r.omega.size > 50
    (True, True)
    """
    if rtol <= 0 or max_refinements < 0:
        raise OptionsError(f"rtol > 0 and max_refinements ≥ 0 required, found {rtol}, {max_refinements}")
    check_keywords("mu_sweep", options, MUSSV_SETTINGS)
    kw = dict(method=method, solver=solver, lower=lower, **options)
    dt = None
    given = isinstance(system_or_response, np.ndarray) and system_or_response.ndim == 3
    if given:
        if omega is None:
            raise DimensionError("a precomputed response needs its frequency grid omega")
        omega = check_grid(omega)
        M = np.asarray(system_or_response)
        if M.shape[0] != omega.size:
            raise DimensionError(f"response has {M.shape[0]} frequencies, omega has {omega.size}")
        evaluate = None
    else:
        evaluate, dt = _evaluator(system_or_response, controller, n_meas, n_con)
        if omega is None:
            systems = [system_or_response] + ([controller] if controller is not None else [])
            omega = (default_grid(*systems, characteristic=True, dc=True) if dt is None
                     else _discrete_grid(dt, *systems))
        omega = check_grid(omega)
        M = evaluate(omega)
    result = _with_omega(_bounds(M, blocks, n_jobs, seed=rng, **kw), omega)
    record = {"rounds": 0, "converged": not refine, "added": 0}
    params = None
    if refine and evaluate is not None:
        params = result.diagnostics.get("fast_params")
        prev_peak = result.peak_upper
        for round_ in range(1, max_refinements + 1):
            w = result.omega
            k = result.peak_index
            bracket = (w[min(k + 1, w.size - 1)] - w[max(k - 1, 0)]) / max(w[k], 1e-300)
            # a peak at ω = 0 has no relative bracket: it is located once the value settles
            located = bracket <= 2 * rtol or w[k] == 0
            if round_ > 1 and located and abs(result.peak_upper - prev_peak) <= rtol * prev_peak:
                record["converged"] = True
                break
            new = np.unique(_new_points(w, k))
            if new.size == 0:
                record["converged"] = True
                break
            nearest = np.abs(np.log(np.maximum(new, 1e-300))[:, None]
                             - np.log(np.maximum(w, 1e-300))[None, :]).argmin(axis=1)
            warm = None if not isinstance(params, np.ndarray) else params[nearest]
            extra = _with_omega(_bounds(evaluate(new), blocks, n_jobs,
                                        warm_start=warm, seed=rng + round_, **kw), new)
            prev_peak = result.peak_upper
            merged_omega = np.concatenate([w, new])
            order = np.argsort(merged_omega)
            result = concatenate([result, extra], order=order)
            if isinstance(params, np.ndarray):
                params = np.concatenate([params, extra.diagnostics["fast_params"]], axis=0)[order]
            record["rounds"] = round_
            record["added"] += int(new.size)
        else:
            w, k = result.omega, result.peak_index
            record["converged"] = bool((w[min(k + 1, w.size - 1)] - w[max(k - 1, 0)]) / max(w[k], 1e-300)
                                       <= 2 * rtol)
        if not record["converged"]:
            warnings.warn(f"peak refinement stopped after {max_refinements} rounds before reaching rtol={rtol}",
                          RuntimeWarning, stacklevel=2)
        w, k = result.omega, result.peak_index
        record["bracket"] = (float(w[max(k - 1, 0)]), float(w[min(k + 1, w.size - 1)]))
    diagnostics = dict(result.diagnostics)
    diagnostics["refinement"] = record
    diagnostics["dt"] = dt
    if infinity and evaluate is not None and dt is None:
        limit = high_frequency_limit(system_or_response, controller, n_meas, n_con)
        diagnostics["infinity"] = _with_omega(_bounds(limit, blocks, 1, seed=rng, **kw), np.array([np.inf]))
    if isinstance(result.diagnostics.get("fast_params"), list) and isinstance(params, np.ndarray):
        diagnostics["fast_params"] = params
    from dataclasses import replace

    return replace(result, diagnostics=diagnostics)
