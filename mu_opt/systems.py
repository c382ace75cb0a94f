"""Conversion and validation of LTI systems at the public boundary.

mu_opt takes python-control objects (``StateSpace``, ``TransferFunction``), ``(A, B, C, D)`` tuples or static
gain arrays, and always hands back python-control ``StateSpace`` objects. Validation happens here once:
finiteness, properness, consistent shapes and the split of a generalized plant into its channels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .exceptions import DimensionError, ModelError

__all__ = ["as_statespace", "statespace_data", "PlantPartition", "partition_plant", "is_stable",
           "balance_realization", "STABILITY_TOLERANCE"]

STABILITY_TOLERANCE = 1e-9
"""Poles with real part below ``-STABILITY_TOLERANCE·max(1, |λ|)`` count as stable; poles of weights placed
at −1e-6…−1e-8 (near-integrators) are therefore stable, poles on the axis are not."""


def _real_array(x, name: str) -> np.ndarray:
    """``x`` as a float array; ``ModelError`` if it has complex entries with a nonzero imaginary part (numpy's
    conversion would drop it silently) or is not numeric."""
    arr = np.asarray(x)
    if arr.dtype.kind == "c":
        if np.any(arr.imag != 0):
            raise ModelError(f"the system's {name} matrix has complex entries; mu_opt works with real "
                             f"state-space models (a complex model has no real realization of that size)")
        arr = arr.real
    try:
        return arr.astype(float)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"the system's {name} matrix must hold real numbers: {exc}") from exc


def statespace_data(sys) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return float arrays (A, B, C, D) of a system, a tuple or a static gain, checked for finiteness."""
    import control

    if isinstance(sys, tuple) and len(sys) == 4:
        A, B, C, D = (np.atleast_2d(_real_array(x, name)) for x, name in zip(sys, "ABCD"))
        n = A.shape[0] if A.size else 0
        D = np.atleast_2d(D)
        shapes = (A.shape, B.shape, C.shape, D.shape)
        try:
            A = A.reshape(n, n)
            B = B.reshape(n, D.shape[1]) if n else np.zeros((0, D.shape[1]))
            C = C.reshape(D.shape[0], n) if n else np.zeros((D.shape[0], 0))
        except ValueError as exc:
            raise DimensionError(f"inconsistent state-space shapes A{shapes[0]}, B{shapes[1]}, C{shapes[2]}, "
                                 f"D{shapes[3]}; expected A n×n, B n×m, C p×n, D p×m") from exc
    elif isinstance(sys, control.TransferFunction):
        return statespace_data(_tf_to_ss(sys))
    elif isinstance(sys, control.StateSpace):
        if not sys.isctime():
            raise ModelError("mu_opt works with continuous-time systems; convert a discrete-time model first")
        A, B, C, D = (_real_array(x, name) for x, name in zip((sys.A, sys.B, sys.C, sys.D), "ABCD"))
        n = A.shape[0]
        B = B.reshape(n, D.shape[1])
        C = C.reshape(D.shape[0], n)
    else:
        arr = np.asarray(sys)
        if arr.dtype.kind not in "biufc" or arr.ndim > 2:
            hint = ""
            if type(sys).__name__ in ("UncertainSystem", "UncertainMatrix"):
                hint = ("; pull the uncertainty out with .to_lft() (mu_opt.musyn takes the uncertain plant "
                        "itself), or take .nominal()")
            raise ModelError(f"cannot interpret a {type(sys).__name__} as an LTI system{hint}")
        D = np.atleast_2d(_real_array(arr, "static gain"))
        A, B, C = np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0))
    _check_shapes(A, B, C, D)
    for name, x in zip("ABCD", (A, B, C, D)):
        if not np.all(np.isfinite(x)):
            raise ModelError(f"the system's {name} matrix has non-finite entries")
    return A, B, C, D


def _tf_to_ss(tf):
    import control

    if not tf.isctime():
        raise ModelError("mu_opt works with continuous-time systems; convert a discrete-time model first")
    for i in range(tf.noutputs):
        for j in range(tf.ninputs):
            num, den = np.trim_zeros(np.atleast_1d(tf.num[i][j]), "f"), np.trim_zeros(np.atleast_1d(tf.den[i][j]), "f")
            if den.size == 0:
                raise ModelError(f"transfer function entry ({i}, {j}) has a zero denominator")
            if num.size > den.size:
                raise ModelError(f"transfer function entry ({i}, {j}) is improper (numerator degree {num.size - 1} "
                                 f"> denominator degree {den.size - 1}); mu_opt needs proper models")
    return control.ss(tf)


def _check_shapes(A, B, C, D) -> None:
    n = A.shape[0]
    if A.shape != (n, n):
        raise DimensionError(f"A must be square, found shape {A.shape}")
    if B.shape[0] != n or C.shape[1] != n or B.shape[1] != D.shape[1] or C.shape[0] != D.shape[0]:
        raise DimensionError(f"inconsistent state-space shapes A{A.shape}, B{B.shape}, C{C.shape}, D{D.shape}")


def as_statespace(sys):
    """Return ``sys`` as a continuous-time python-control ``StateSpace`` (validated)."""
    import control

    if isinstance(sys, control.StateSpace):
        statespace_data(sys)
        return sys
    A, B, C, D = statespace_data(sys)
    return control.ss(A, B, C, D)


def balance_realization(A: np.ndarray, B: np.ndarray, C: np.ndarray):
    """Diagonal state similarity (T⁻¹AT, T⁻¹B, CT) balancing the square matrix [[A, B], [C, 0]].

    Balancing A alone can leave B or C badly scaled (a D-scaled plant with poles spread over many decades,
    a controller with entries up to 1e9); including B and C keeps the whole realization balanced
    (Parlett–Reinsch balancing through LAPACK ``gebal``). The input-output map is unchanged.

    Returns
    -------
    A, B, C : ndarray
        The balanced realization.
    scale : ndarray, shape (n,)
        The diagonal of T.
    """
    import scipy.linalg

    n = A.shape[0]
    if n == 0:
        return A, B, C, np.ones(0)
    k = max(B.shape[1], C.shape[0])
    square = np.zeros((n + k, n + k))
    square[:n, :n] = A
    square[:n, n:n + B.shape[1]] = B
    square[n:n + C.shape[0], :n] = C
    _, (scale, _) = scipy.linalg.matrix_balance(square, permute=False, separate=True)
    scale = scale[:n]
    return A * (1 / scale)[:, None] * scale[None, :], B / scale[:, None], C * scale[None, :], scale


def is_stable(A: np.ndarray, tolerance: float = STABILITY_TOLERANCE) -> bool:
    """True when A is empty or every eigenvalue λ of A has Re λ < −tolerance·max(1, |λ|).

    With the default tolerance the near-integrator weight poles at −1e-6…−1e-8 count as stable, while poles
    on the imaginary axis (up to round-off) do not.
    """
    if A.size == 0:
        return True
    return eigenvalues_stable(np.linalg.eigvals(A), tolerance)


def eigenvalues_stable(ev: np.ndarray, tolerance: float = STABILITY_TOLERANCE) -> bool:
    """The test of ``is_stable`` on eigenvalues already computed (True for none)."""
    ev = np.asarray(ev)
    return bool(np.all(ev.real < -tolerance * np.maximum(1.0, np.abs(ev))))


@dataclass(frozen=True)
class PlantPartition:
    """A generalized plant split into its channels, inputs [w; u], outputs [z; y].

    Attributes
    ----------
    A, B1, B2, C1, C2, D11, D12, D21, D22 : ndarray
        The partitioned realization.
    n_states, n_w, n_u, n_z, n_y : int
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    D22: np.ndarray

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_w(self) -> int:
        return self.B1.shape[1]

    @property
    def n_u(self) -> int:
        return self.B2.shape[1]

    @property
    def n_z(self) -> int:
        return self.C1.shape[0]

    @property
    def n_y(self) -> int:
        return self.C2.shape[0]


def partition_plant(P, n_meas: int, n_con: int) -> PlantPartition:
    """Split a generalized plant into (A, B1, B2, C1, C2, D11, D12, D21, D22).

    Raises
    ------
    DimensionError
        If ``n_meas``/``n_con`` are not positive integers smaller than P's output/input counts.
    """
    A, B, C, D = statespace_data(P)
    n_out, n_in = D.shape
    for name, value, total, what in (("n_meas", n_meas, n_out, "outputs"), ("n_con", n_con, n_in, "inputs")):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise DimensionError(f"{name} must be a positive integer, found {value!r}")
        if value >= total:
            raise DimensionError(f"{name}={value} leaves no performance channels: P has {total} {what}, "
                                 f"expected {name} < {total}")
    nz, nw = n_out - n_meas, n_in - n_con
    return PlantPartition(A=A, B1=B[:, :nw], B2=B[:, nw:], C1=C[:nz], C2=C[nz:],
                          D11=D[:nz, :nw], D12=D[:nz, nw:], D21=D[nz:, :nw], D22=D[nz:, nw:])
