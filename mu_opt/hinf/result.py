"""The result of an H∞ synthesis."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..status import Status

__all__ = ["HinfResult"]


@dataclass(frozen=True)
class HinfResult:
    """Outcome of ``mu_opt.hinfsyn``.

    Attributes
    ----------
    controller : control.StateSpace or None
        Controller y → u (``n_con`` outputs, ``n_meas`` inputs). ``None`` only with a status other than
        ``SUCCESS``/``INACCURATE`` (infeasible γ range, solver failure, time limit): mu_opt never returns a
        controller that does not meet the γ it reports.
    gamma : float
        The achieved ‖F_l(P, K)‖∞, recomputed independently of the solver by ``mu_opt.verify_controller``
        (``inf`` when there is no controller).
    gamma_solver : float
        The γ the solver certified for the controller it built (the backed-off level, ``backoff·γ_opt``).
    gamma_optimal : float
        The solver's estimate of the optimal γ (lower end of what it could certify).
    closed_loop : control.StateSpace or None
        F_l(P, K), states ordered [x_P; x_K].
    status : Status
        ``SUCCESS``; ``INACCURATE`` when the achieved norm exceeds ``gamma_solver`` beyond tolerance, or when
        an LMI γ_opt claim was contradicted (verified norms, Riccati tests, lower bound) and fixed-γ probes
        could not bracket the optimum within ``backoff``, or when a Riccati answer stayed contradicted by its
        own controller on every realization tried (the reported ``gamma`` is still the achieved one);
        ``INFEASIBLE``, ``SOLVER_FAILED`` or ``TIME_LIMIT`` without a controller.
    diagnostics : mapping
        ``method`` (the method whose controller is returned: the lowest verified norm of those tried),
        ``methods_tried`` (method → lowest verified norm of its stabilizing controllers), ``solver``,
        ``iterations``, ``gamma_lower``/``gamma_upper`` bracket, ``cond_X``,
        ``cond_Y``, ``timings`` (seconds per step), ``warnings`` (list of str), ``fallback`` (why another
        method ran), ``check`` (the ``ControllerCheck``), ``bounds`` (Parrott lower bound, cross-check
        evidence and disagreements, probe record; see docs/hinf.md).
    """

    controller: Any
    gamma: float
    gamma_solver: float
    gamma_optimal: float
    closed_loop: Any
    status: Status
    diagnostics: Mapping[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when a controller is returned with a certified γ (status SUCCESS or INACCURATE)."""
        return self.controller is not None and self.status in (Status.SUCCESS, Status.INACCURATE)
