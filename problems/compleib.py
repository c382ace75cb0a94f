"""COMPleib: the control design test problems of Leibfritz's COnstrained Matrix-optimization Problem library.

Source: F. Leibfritz, "COMPleib: COnstrained Matrix-optimization Problem library -- a collection of test
examples for nonlinear semidefinite programs, control system design and related problems", Tech. report,
Univ. Trier, 2004 (COMPleib 1.1; data evaluated from its ``COMPleib.m`` and ``.mat`` files of 09.03.2005).

Every problem is the continuous-time generalized plant

    dx/dt = A x + B1 w + B2 u,   z = C1 x + D11 w + D12 u,   y = C2 x + D21 w   (D22 = 0),

stored in ``data/compleib.npz`` (keys ``NAME/A``, ``NAME/B1``, …, ``NAME/D21``) with its dimensions
(``nx``, ``nw``, ``nu``, ``nz``, ``ny``) in ``data/compleib.json``. For the problems with
``hinf_defined = false`` COMPleib gives only A, B, C; their performance channel is ``COMPleib.m``'s default
(B1 = I, C1 = I, D12 = [0; I], D11 = 0, D21 = 0), so ``compleib_names()`` leaves them out unless asked.
CM6, CM6_IS and most problems above 130 states are not included.

``get_problem("compleib:AC1")`` builds a problem by name (the family is registered by
``problems.register_all``; the 117 problems are not in ``mu-opt list``).
"""

from __future__ import annotations

import difflib
import functools
import json
import re
from importlib.resources import files
from typing import NamedTuple

import numpy as np

from mu_opt.exceptions import MuOptError

__all__ = ["SOURCE", "CompleibMatrices", "UnknownProblemError", "compleib_names", "compleib_info",
           "compleib_data", "compleib_plant", "compleib_problem"]

_DATA = files("problems").joinpath("data")
_MATRICES = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")


class UnknownProblemError(MuOptError, KeyError):
    """No COMPleib problem of that name (the message lists close matches)."""

    def __str__(self) -> str:
        return str(self.args[0])


class CompleibMatrices(NamedTuple):
    """The data of one COMPleib problem: x' = A x + B1 w + B2 u, z = C1 x + D11 w + D12 u, y = C2 x + D21 w.

    Shapes: A (nx, nx), B1 (nx, nw), B2 (nx, nu), C1 (nz, nx), C2 (ny, nx), D11 (nz, nw), D12 (nz, nu),
    D21 (ny, nw).
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray


@functools.lru_cache(maxsize=1)
def _catalog() -> dict:
    return json.loads(_DATA.joinpath("compleib.json").read_text(encoding="utf-8"))


@functools.lru_cache(maxsize=1)
def _arrays() -> dict[str, np.ndarray]:
    with _DATA.joinpath("compleib.npz").open("rb") as handle, np.load(handle) as arrays:
        return {key: arrays[key] for key in arrays.files}


SOURCE = _catalog()["source"]


def _natural_key(name: str) -> list:
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def _resolve(name: str) -> str:
    problems = _catalog()["problems"]
    by_upper = {key.upper(): key for key in problems}
    if isinstance(name, str) and name.upper() in by_upper:
        return by_upper[name.upper()]
    query = str(name).upper()
    prefixed = sorted((key for key in by_upper if key.startswith(query)), key=_natural_key)
    similar = difflib.get_close_matches(query, list(by_upper), n=6, cutoff=0.6)
    close = list(dict.fromkeys(prefixed + similar))[:6]
    hint = f"; close matches: {', '.join(by_upper[c] for c in close)}" if close else ""
    raise UnknownProblemError(f"unknown COMPleib problem {name!r}{hint} (compleib_names(hinf_only=False) lists "
                              f"all {len(problems)})")


def compleib_names(hinf_only: bool = True, max_states: int | None = None) -> list[str]:
    """Names of the COMPleib problems, in natural order (AC1, AC2, …, AC10).

    Parameters
    ----------
    hinf_only : bool
        Keep only the problems with a performance channel of their own (``hinf_defined`` in the json).
    max_states : int, optional
        Keep only the problems with at most this many states.

    Examples
    --------
    >>> compleib_names(max_states=4)[:3]
    ['AC4', 'AC12', 'AC15']
    """
    problems = _catalog()["problems"]
    names = [name for name, entry in problems.items()
             if (entry["hinf_defined"] or not hinf_only) and (max_states is None or entry["nx"] <= max_states)]
    return sorted(names, key=_natural_key)


def compleib_info(name: str) -> dict:
    """The json entry of ``name``: ``nx``, ``nw``, ``nu``, ``nz``, ``ny``, ``hinf_defined``, ``data`` (its origin)."""
    return dict(_catalog()["problems"][_resolve(name)])


def compleib_data(name: str) -> CompleibMatrices:
    """The matrices (A, B1, B2, C1, C2, D11, D12, D21) of the COMPleib problem ``name`` (case-insensitive).

    Raises
    ------
    UnknownProblemError
        For a name COMPleib does not have (a ``KeyError``; the message lists close matches).

    Examples
    --------
    >>> compleib_data("AC1").A.shape
    (5, 5)
    """
    key = _resolve(name)
    arrays = _arrays()
    return CompleibMatrices(*(np.array(arrays[f"{key}/{m}"], dtype=float) for m in _MATRICES))


def compleib_plant(name: str):
    """The generalized plant of ``name``: inputs [w; u], outputs [z; y], D22 = 0.

    Returns
    -------
    plant : control.StateSpace
        nx states, nw + nu inputs, nz + ny outputs.
    n_meas, n_con : int
        ny and nu (the last outputs and inputs of ``plant``).
    """
    import control

    m = compleib_data(name)
    B = np.hstack([m.B1, m.B2])
    C = np.vstack([m.C1, m.C2])
    D = np.block([[m.D11, m.D12], [m.D21, np.zeros((m.D21.shape[0], m.D12.shape[1]))]])
    (nz, nw), (ny, nu) = m.D11.shape, (m.C2.shape[0], m.B2.shape[1])
    names = {"inputs": [f"w[{i}]" for i in range(nw)] + [f"u[{i}]" for i in range(nu)],
             "outputs": [f"z[{i}]" for i in range(nz)] + [f"y[{i}]" for i in range(ny)]}
    return control.ss(m.A, B, C, D, name=_resolve(name), **names), ny, nu


def compleib_problem(name: str):
    """The COMPleib problem ``name`` as a ``mu_opt.Problem`` named ``"compleib:NAME"``: H∞ synthesis, one full
    complex performance block closing z → w (MATLAB ``[[nw, nz]]``)."""
    from mu_opt.problem import Problem

    key = _resolve(name)
    info = compleib_info(key)
    plant, n_meas, n_con = compleib_plant(key)
    channel = ("its own performance channel" if info["hinf_defined"]
               else "COMPleib.m's default channel (B1 = I, C1 = I)")
    return Problem(name=f"compleib:{key}", plant=plant, n_meas=n_meas, n_con=n_con,
                   blocks=[[info["nw"], info["nz"]]], source=f"{SOURCE}: problem {key}",
                   description=f"COMPleib {key}: {info['nx']} states, H∞ synthesis on {channel}.",
                   metadata={"compleib_name": key, **info})
