"""The result of ``mu_opt.hinfstruct`` and its per-start records."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..status import Status

__all__ = ["HinfstructResult", "StartRecord"]


@dataclass(frozen=True)
class StartRecord:
    """One start of the synthesis.

    Attributes
    ----------
    kind : str
        ``"warm"`` (options.initial), ``"full_order"`` (projected ``hinfsyn`` controller), ``"initial"``
        (the structure's initial value) or ``"random"``, in the order they run.
    gamma : float
        Exact worst-case closed-loop H∞ norm of the start's final parameters (``inf`` if not stabilizing).
    gamma_grid : float
        Largest σ̄ on the start's final frequency set (≤ ``gamma``).
    stable : bool
        The final parameters stabilize every plant.
    stabilized : bool
        The start was not stabilizing and the spectral-abscissa descent made it so.
    iterations : int
        IPOPT iterations over all rounds.
    rounds : int
        Solve / refine rounds.
    converged : bool
        Grid value and exact norm agreed within the tolerance.
    time : float
        Seconds.
    message : str
        Why a start was skipped or stopped, else ``""``.
    theta : ndarray
        Final parameters.
    """

    kind: str
    gamma: float
    gamma_grid: float
    stable: bool
    stabilized: bool
    iterations: int
    rounds: int
    converged: bool
    time: float
    message: str
    theta: np.ndarray


@dataclass(frozen=True)
class HinfstructResult:
    """Outcome of ``mu_opt.hinfstruct``.

    Attributes
    ----------
    controller : control.StateSpace or None
        The structured controller y → u at the best parameters; ``None`` when no start stabilized.
    gamma : float
        Exact worst-case ‖F_l(P_i, K)‖∞ over the plants, recomputed by ``mu_opt.verify_controller`` (``inf``
        without a controller).
    gamma_grid : float
        Largest σ̄ on the final frequency set of the best start (a lower bound of ``gamma``).
    peak_frequency : float
        rad/s where the active plant's norm is attained (``inf`` for the high-frequency limit).
    gammas : tuple of float
        Exact norm for each plant.
    active_plant : int
        Index of the plant with the largest norm.
    theta : ndarray
        The structure's full parameter vector (a warm start for the next call, ``options.initial``).
    parameters : mapping
        Parameters by name: ``{block name: {parameter: value}}``.
    status : Status
        ``SUCCESS`` (the best start's exchange converged), ``MAX_ITERATIONS`` / ``TIME_LIMIT`` (best found so
        far, its γ still exact), ``INFEASIBLE`` (no start stabilized every plant; no controller).
    starts : tuple of StartRecord
    omega : ndarray
        The best start's final frequency set (rad/s, ``inf`` included).
    timings : mapping
        Seconds: ``full_order`` (hinfsyn), ``starts`` (sum over starts), ``verify``, ``total``.
    """

    controller: Any
    gamma: float
    gamma_grid: float
    peak_frequency: float
    gammas: tuple
    active_plant: int
    theta: np.ndarray
    parameters: Mapping[str, Any]
    status: Status
    starts: tuple
    omega: np.ndarray
    timings: Mapping[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when a stabilizing controller is returned."""
        return self.controller is not None
