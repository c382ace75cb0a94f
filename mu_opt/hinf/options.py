"""Options of the H∞ synthesis engine (one frozen dataclass, validated when made)."""

from __future__ import annotations

import importlib.util
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..exceptions import OptionsError
from ..options_base import options_class, unknown_name_message

__all__ = ["HINF_METHODS", "HinfOptions"]

HINF_METHODS = ("auto", "lmi", "riccati", "slycot")
"""Accepted values of ``HinfOptions.method`` / ``hinfsyn(method=...)``."""


@options_class
@dataclass(frozen=True)
class HinfOptions:
    """Settings of ``mu_opt.hinfsyn``.

    Attributes
    ----------
    method : str
        ``"auto"`` (Riccati where its assumptions hold, else the LMI; the LMI also when Riccati fails),
        ``"lmi"``, ``"riccati"`` or ``"slycot"`` (SLICOT SB10AD through python-control).
    gamma_tolerance : float
        Relative accuracy of γ_opt: the width of the final Riccati bisection bracket, and the tolerance of the
        check that the achieved norm meets the claimed γ.
    backoff : float
        LMI suboptimality factor ≥ 1: the controller is rebuilt at ``backoff·γ_opt`` with a conditioning
        objective on X, Y (1.01–1.1 keeps X, Y, I − XY and the controller well-conditioned).
    riccati_backoff : float
        The same for the Riccati central controller, built at ``riccati_backoff·γ_upper`` (the feasible end
        of the bisection bracket); Z∞ = (I − γ⁻²Y∞X∞)⁻¹ is singular at γ_opt itself.
    solver : str
        cvxpy SDP solver name for the LMI method (``"CLARABEL"``, ``"SCS"``, ``"CVXOPT"``, ...).
    solver_settings : mapping
        Extra keyword arguments passed to ``cvxpy.Problem.solve``. With Clarabel each key must be a
        ``clarabel.DefaultSettings`` attribute or a keyword of ``Problem.solve`` itself (checked when made).
    time_limit : float
        Wall-clock limit in seconds for one synthesis (checked between steps and passed to Clarabel).
    gamma_max : float
        γ above which the problem counts as infeasible: no controller is returned and the status is
        ``INFEASIBLE``.
    max_iterations : int
        Bound on the Riccati bisection steps.
    coupling_margin : float
        ε in the LMI reconstruction constraint [Y I; I X] ⪰ ε I (keeps I − XY invertible).
    strictness : float
        δ in the strict LMIs written as ``L ⪯ −δ I``.
    regularization : float
        ε used to perturb a (nearly) rank-deficient D12/D21 on the Riccati path, with a warning.
    rank_tolerance : float
        Relative singular-value threshold below which D12/D21 count as rank-deficient and a mode counts as
        uncontrollable/unobservable in the PBH tests.
    verify_tolerance : float
        Relative tolerance of the final check ‖F_l(P, K)‖∞ ≤ γ_solver·(1 + tol).
    lmi_form : str
        ``"auto"`` (default): ``"structured"`` for plants of 10 or more states when cvxopt is installed
        (19–28× less CPU than ``"full"`` at 20–40 states, about equal at 4–6; ``benchmarks/hinf_lmi_forms.py``),
        ``"full"`` otherwise; ``solver`` applies to the full form, its fallbacks and the feasibility probes, so
        ``lmi_form="full"`` keeps every solve on the chosen cvxpy solver.
        ``"full"``: the γ minimization keeps Â as a variable (robust default); ``"split"``: Â eliminated
        exactly, two LMIs of size n + n_w + n_z (about 2–3× faster for 20–40 states, but its interior-point
        path can stall short of γ_opt on lightly damped plants; the rebuild uses the split form either way);
        ``"elimination"``: the projected LMIs in X, Y only (Gahinet–Apkarian 1994, Thm 4.3), B̂, Ĉ, D̂ from a small
        SDP with X, Y fixed; falls back to ``"full"`` when its γ minimization is inaccurate or the rebuild fails
        (it stalls on the paper's axis-3 problem like ``"split"``; see docs/hinf.md for timings);
        ``"structured"``: the elimination form with its γ minimization on CVXOPT's ``conelp`` and a KKT solver
        that forms the normal equations from the LMIs' rank-two structure (O(n⁴) per iteration instead of
        O(n⁶)); falls back to ``"full"`` like ``"elimination"``.
    lmi_direct : bool
        Build the LMI controller from the γ-minimizing solution first and keep it if it achieves
        ``backoff·γ_opt`` (no second solve, about half the time); otherwise, or with ``False``, rebuild with the
        conditioning solve.
    """

    method: str = "auto"
    gamma_tolerance: float = 1e-3
    backoff: float = 1.01
    riccati_backoff: float = 1.002
    solver: str = "CLARABEL"
    solver_settings: Mapping[str, Any] = field(default_factory=dict)
    time_limit: float = 600.0
    gamma_max: float = 1e8
    max_iterations: int = 100
    coupling_margin: float = 1e-3
    strictness: float = 1e-8
    regularization: float = 1e-6
    rank_tolerance: float = 1e-9
    verify_tolerance: float = 1e-3
    lmi_form: str = "auto"
    lmi_direct: bool = True

    def __post_init__(self) -> None:
        if self.method not in HINF_METHODS:
            raise OptionsError(f"method must be one of {HINF_METHODS}, found {self.method!r}")
        for name in ("gamma_tolerance", "time_limit", "gamma_max", "coupling_margin", "strictness",
                     "regularization", "rank_tolerance", "verify_tolerance"):
            value = getattr(self, name)
            if not isinstance(value, (int, float, np.floating)) or not np.isfinite(value) or value <= 0:
                raise OptionsError(f"{name} must be a positive finite number, found {value!r}")
        if not (self.gamma_tolerance < 0.5):
            raise OptionsError(f"gamma_tolerance must be below 0.5, found {self.gamma_tolerance}")
        for name in ("backoff", "riccati_backoff"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.floating)) and 1.0 <= value <= 2.0):
                raise OptionsError(f"{name} must lie in [1, 2], found {value!r}")
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, (int, np.integer)) \
                or self.max_iterations < 1:
            raise OptionsError(f"max_iterations must be a positive integer, found {self.max_iterations!r}")
        if not isinstance(self.lmi_direct, bool):
            raise OptionsError(f"lmi_direct must be a bool, found {self.lmi_direct!r}")
        if self.lmi_form not in ("auto", "full", "split", "elimination", "structured"):
            raise OptionsError(f"lmi_form must be 'auto', 'full', 'split', 'elimination' or 'structured', found "
                               f"{self.lmi_form!r}")
        if not isinstance(self.solver, str) or not self.solver:
            raise OptionsError(f"solver must be a cvxpy solver name, found {self.solver!r}")
        if not isinstance(self.solver_settings, Mapping):
            raise OptionsError(f"solver_settings must be a mapping, found {type(self.solver_settings).__name__}")
        object.__setattr__(self, "solver", self.solver.upper())
        object.__setattr__(self, "solver_settings", dict(self.solver_settings))
        _check_solver_settings(self.solver, self.solver_settings)


_CVXPY_KEYWORDS = ("verbose", "warm_start", "gp", "qcp", "requires_grad", "enforce_dpp", "ignore_dpp",
                   "canon_backend", "bibtex", "nlp", "solver_path", "use_quad_obj", "accept_unknown")
"""Keys of ``solver_settings`` that cvxpy itself consumes (``Problem.solve`` keywords and cvxpy's Clarabel
interface's own), accepted besides Clarabel's settings."""


def _check_solver_settings(solver: str, settings: dict) -> None:
    """Clarabel settings must be ``clarabel.DefaultSettings`` attributes of the right type; others pass as is."""
    if solver != "CLARABEL" or not settings or importlib.util.find_spec("clarabel") is None:
        return
    import clarabel

    defaults = clarabel.DefaultSettings()
    valid = [name for name in dir(defaults) if not name.startswith("_") and not callable(getattr(defaults, name))]
    for key, value in settings.items():
        if key in _CVXPY_KEYWORDS:
            continue
        if key not in valid:
            raise OptionsError(unknown_name_message("HinfOptions.solver_settings (Clarabel)", "setting", key,
                                                    set(valid) | set(_CVXPY_KEYWORDS)))
        try:
            setattr(defaults, key, value)
        except (TypeError, ValueError) as exc:
            raise OptionsError(f"HinfOptions.solver_settings: Clarabel setting {key!r} cannot be {value!r} "
                               f"({exc})") from exc
