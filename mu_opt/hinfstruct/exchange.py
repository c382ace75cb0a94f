"""The frequency set of the epigraph NLP and its refinement from the exact H∞ norm (fixed_order.md, sec. 4).

The initial set spans the plants' and the start controller's pole magnitudes two decades beyond, log-spaced.
After each solve the exact norm of every closed loop (``mu_opt.closed_loop_hinf_norm``) gives its peak
frequency; the peak, points 1 % either side of it, and every local maximum of σ̄ on a dense grid above 0.9 ×
the exact norm join the set. The grid value σ̄ on the set is a lower bound of the exact norm, which is an upper
bound for the same parameters (Apkarian & Noll 2006, sec. IV: the active frequencies of the max).
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ModelError
from ..frequency import frequency_response
from ..interconnect import lft_lower_response

__all__ = ["initial_frequencies", "plant_responses", "sigma_max", "refine_frequencies", "DENSE_POINTS"]

DENSE_POINTS = 400
"""Log-spaced frequencies of the dense grid on which near-peaks are looked for."""

_NEAR_PEAK = 0.9
"""Local maxima above this fraction of the exact norm join the set."""

_PEAK_SPREAD = 0.01
"""Relative offset of the two points added either side of a peak."""


def _pole_magnitudes(*A_matrices) -> np.ndarray:
    mags = np.concatenate([np.abs(np.linalg.eigvals(A)) for A in A_matrices if A.size] or [np.zeros(0)])
    return mags[mags > 1e-8]


def frequency_span(*A_matrices) -> tuple[float, float]:
    """(lowest, highest) frequency: the pole magnitudes' range widened by two decades either way."""
    mags = _pole_magnitudes(*A_matrices)
    if mags.size == 0:
        return 1e-2, 1e2
    return float(mags.min()) / 100, float(mags.max()) * 100


def initial_frequencies(span: tuple[float, float], n_points: int, include_zero: bool) -> np.ndarray:
    """``n_points`` log-spaced frequencies over ``span``, with ω = 0 first when ``include_zero``."""
    omega = np.logspace(np.log10(span[0]), np.log10(span[1]), n_points)
    return np.concatenate([[0.0], omega]) if include_zero else omega


def plant_responses(plants_ss, omega: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """The frequencies of ``omega`` where every plant's response is finite, and the responses there.

    Returns ``(omega_kept, [P_i(jω) of shape (n_kept, n_out, n_in)])``."""
    keep = np.ones(omega.size, dtype=bool)
    responses = []
    for plant in plants_ss:
        try:
            response = frequency_response(plant, omega)
        except ModelError:
            response = np.stack([_response_or_nan(plant, w) for w in omega])
        keep &= np.all(np.isfinite(response), axis=(1, 2))
        responses.append(response)
    return omega[keep], [r[keep] for r in responses]


def _response_or_nan(plant, w: float) -> np.ndarray:
    try:
        return frequency_response(plant, [w])[0]
    except ModelError:
        shape = (plant.noutputs, plant.ninputs)
        return np.full(shape, np.nan, dtype=complex)


def sigma_max(responses, controller, omega: np.ndarray, n_meas: int, n_con: int) -> np.ndarray:
    """σ̄(F_l(P_i, K)(jω)) on ``omega`` for every plant: shape (n_plants, n_omega)."""
    if omega.size == 0:
        return np.zeros((len(responses), 0))
    try:
        K = frequency_response(controller, omega)
    except ModelError:
        return np.full((len(responses), omega.size), np.inf)
    values = []
    for response in responses:
        try:
            values.append(np.linalg.norm(lft_lower_response(response, K, n_meas, n_con), ord=2, axis=(1, 2)))
        except ModelError:
            values.append(np.full(omega.size, np.inf))
    return np.array(values)


def refine_frequencies(omega: np.ndarray, peaks, dense_omega: np.ndarray, dense_values: np.ndarray,
                       exact: float, allow_zero: bool) -> np.ndarray:
    """``omega`` with the exact peaks (±1 %) and the dense grid's local maxima above 0.9·exact added."""
    added = []
    for peak in peaks:
        if not np.isfinite(peak):
            continue
        if peak > 0:
            added += [peak * (1 - _PEAK_SPREAD), peak, peak * (1 + _PEAK_SPREAD)]
        elif allow_zero:
            added.append(0.0)
    for values in dense_values:
        interior = (values[1:-1] >= values[:-2]) & (values[1:-1] >= values[2:]) & (values[1:-1] > _NEAR_PEAK * exact)
        added += list(dense_omega[1:-1][interior])
    merged = np.unique(np.concatenate([omega, np.asarray(added, dtype=float)]))
    close = np.concatenate([[False], np.diff(merged) <= 1e-9 * np.maximum(merged[1:], 1e-12)])
    return merged[~close]
