"""Starts of the synthesis and the stabilization phase (fixed_order.md, sec. 5; HIFOO's first phase).

A start that does not stabilize every plant is moved by minimizing the largest spectral abscissa
α(θ) = max_i max Re λ(A_cl,i(θ)) with L-BFGS-B (gradient Re(wᴴ ∂A_cl v)/(wᴴ v) of a simple eigenvalue,
w and v its left and right eigenvectors), stopped as soon as α ≤ −1e-3, from the start and, where that fails,
from three seeded perturbations of it; Burke, Henrion, Lewis, Overton,
"HIFOO — a MATLAB package for fixed-order controller design and H∞ optimization", IFAC ROCOND 2006, sec. 3.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.optimize

__all__ = ["STABILIZATION_TARGET", "stabilize", "random_starts"]

STABILIZATION_TARGET = -1e-3
"""Spectral abscissa at which the stabilization phase stops."""


_ATTEMPTS = 4
"""Descents tried: from the start, then from three perturbations of it (a start such as all-zero PID gains is a
saddle of the abscissa, where the gradient vanishes)."""

_TRUST = 10.0
"""Each descent stays within θ₀ ± 10·(1 + |θ₀|) (and the block's bounds): no jump to a far, degenerate point."""

_NOT_FINITE = 1e10
"""Abscissa reported where the closed-loop matrix is not finite (the descent backs off)."""


class _Stabilized(Exception):
    def __init__(self, theta):
        super().__init__()
        self.theta = theta


def _abscissa_and_gradient(jacobian_functions, theta):
    worst, gradient = -np.inf, np.zeros(theta.size)
    for function in jacobian_functions:
        vec_a, jac = function(theta)
        vec_a = np.array(vec_a, dtype=float).ravel()
        n = int(round(np.sqrt(vec_a.size)))
        A = vec_a.reshape(n, n, order="F")
        if not np.all(np.isfinite(A)):
            return _NOT_FINITE, np.zeros(theta.size)
        ev, left, right = scipy.linalg.eig(A, left=True, right=True)
        k = int(np.argmax(ev.real))
        if ev[k].real <= worst:
            continue
        w, v = left[:, k], right[:, k]
        sensitivity = np.outer(np.conj(w), v) / np.vdot(w, v)
        worst = float(ev[k].real)
        gradient = np.array(jac, dtype=float).T @ sensitivity.real.ravel(order="F")
    return worst, gradient


def stabilize(functions, plants, theta: np.ndarray, lower: np.ndarray, upper: np.ndarray, fixed: np.ndarray,
              max_iterations: int) -> tuple[np.ndarray, bool]:
    """Parameters near ``theta`` that stabilize every plant, and whether that succeeded."""
    jacobians = [functions.closed_loop_jacobian(plant) for plant in plants]
    free = ~fixed

    def full(z):
        out = theta.copy()
        out[free] = z
        return out

    def objective(z):
        value, gradient = _abscissa_and_gradient(jacobians, full(z))
        if value <= STABILIZATION_TARGET and functions.stabilizes(plants, full(z)):
            raise _Stabilized(full(z))
        return value, gradient[free]

    if not np.any(free):
        return theta, functions.stabilizes(plants, theta)
    rng = np.random.default_rng(0)
    for attempt in range(_ATTEMPTS):
        z0 = theta[free] if attempt == 0 else theta[free] + 0.1 * (1 + np.abs(theta[free])) * \
            rng.standard_normal(int(free.sum()))
        z0 = np.clip(z0, lower[free], upper[free])
        box = _TRUST * (1 + np.abs(z0))
        bounds = list(zip(np.maximum(lower[free], z0 - box), np.minimum(upper[free], z0 + box)))
        try:
            scipy.optimize.minimize(objective, z0, jac=True, method="L-BFGS-B", bounds=bounds,
                                    options={"maxiter": max_iterations, "maxfun": 4 * max_iterations})
        except _Stabilized as done:
            return done.theta, True
    return theta, False


def random_starts(theta: np.ndarray, fixed: np.ndarray, lower: np.ndarray, upper: np.ndarray, count: int,
                  scale: float, seed: int) -> list[np.ndarray]:
    """``count`` perturbations θ + scale·(1 + |θ|)·N(0, 1) of the free entries, clipped to the bounds."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        step = scale * (1 + np.abs(theta)) * rng.standard_normal(theta.size)
        out.append(np.clip(np.where(fixed, theta, theta + step), lower, upper))
    return out
