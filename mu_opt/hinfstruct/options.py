"""Options of ``mu_opt.hinfstruct`` (one frozen dataclass, validated when made)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import OptionsError
from ..options_base import options_class

__all__ = ["HinfstructOptions"]


@options_class
@dataclass(frozen=True)
class HinfstructOptions:
    """Settings of ``mu_opt.hinfstruct``.

    Attributes
    ----------
    initial : array_like or None
        A warm start: the structure's full parameter vector (e.g. the previous D-K iterate's
        ``HinfstructResult.theta``). The structure's own initial value is always tried as well.
    full_order_start : bool
        Also start from the full-order ``mu_opt.hinfsyn`` controller of the first plant, projected onto the
        structure (``TunableBlock.project``).
    n_random_starts : int
        Further starts: the warm (else the initial) parameters perturbed by ``random_scale·(1 + |θ|)·N(0, 1)``.
    random_scale : float
        Relative size of the random perturbations.
    seed : int
        Seed of the random starts (``numpy.random.default_rng``).
    n_frequencies : int
        Log-spaced frequencies of the initial set (plus ω = ∞ and, without integrators, ω = 0).
    max_rounds : int
        Bound on the solve / exact-norm / refine rounds of the frequency exchange per start.
    tolerance : float
        Stop a start when exact norm − grid value ≤ tolerance × exact norm.
    max_iterations : int
        IPOPT iteration limit per round.
    stabilization_iterations : int
        Iteration limit of the spectral-abscissa descent that makes a non-stabilizing start stabilizing.
    time_limit : float
        Wall-clock seconds for the whole call; checked between rounds and starts.
    hessian : {"auto", "exact", "limited-memory"}
        IPOPT's Lagrangian Hessian: exact second derivatives from CasADi, or its quasi-Newton approximation.
        ``"auto"`` takes the exact one unless one evaluation would cost more than about 2·10⁷ instructions
        (the per-point Hessian's size × the number of frequencies): e.g. HE4 with 8 performance channels.
    ipopt : mapping
        Extra IPOPT options (names without the ``ipopt.`` prefix); ``hessian_approximation`` here overrides
        ``hessian``.
    """

    initial: Any = None
    full_order_start: bool = True
    n_random_starts: int = 1
    random_scale: float = 0.1
    seed: int = 0
    n_frequencies: int = 50
    max_rounds: int = 10
    tolerance: float = 1e-3
    max_iterations: int = 300
    stabilization_iterations: int = 300
    time_limit: float = 600.0
    hessian: str = "auto"
    ipopt: Any = None

    def __post_init__(self):
        if self.initial is not None:
            initial = np.asarray(self.initial, dtype=float).ravel()
            if not np.all(np.isfinite(initial)):
                raise OptionsError("HinfstructOptions: initial must be finite")
            object.__setattr__(self, "initial", tuple(float(v) for v in initial))
        for name in ("n_random_starts", "seed", "n_frequencies", "max_rounds", "max_iterations",
                     "stabilization_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise OptionsError(f"HinfstructOptions: {name} must be a non-negative integer, found {value!r}")
        for name, low in (("n_frequencies", 5), ("max_rounds", 1), ("max_iterations", 1)):
            if getattr(self, name) < low:
                raise OptionsError(f"HinfstructOptions: {name} must be ≥ {low}, found {getattr(self, name)}")
        if not isinstance(self.full_order_start, bool):
            raise OptionsError(f"HinfstructOptions: full_order_start must be a bool, found {self.full_order_start!r}")
        for name in ("random_scale", "tolerance", "time_limit"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not value > 0 \
                    or not np.isfinite(value):
                raise OptionsError(f"HinfstructOptions: {name} must be a positive finite number, found {value!r}")
        if self.tolerance >= 0.5:
            raise OptionsError(f"HinfstructOptions: tolerance must be below 0.5, found {self.tolerance}")
        if self.hessian not in ("auto", "exact", "limited-memory"):
            raise OptionsError(f"HinfstructOptions: hessian must be 'auto', 'exact' or 'limited-memory', found "
                               f"{self.hessian!r}")
        ipopt = {} if self.ipopt is None else self.ipopt
        if not isinstance(ipopt, dict) or not all(isinstance(k, str) for k in ipopt):
            raise OptionsError(f"HinfstructOptions: ipopt must be a dict of IPOPT options, found {self.ipopt!r}")
        object.__setattr__(self, "ipopt", dict(ipopt))
