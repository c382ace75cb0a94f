"""Plant transforms used by the H∞ backends, each returning what undoes it on the controller.

- ``remove_d22``: loop-shift D22 to zero; a controller K̂ for the shifted plant becomes
  K = K̂ (I + D22 K̂)⁻¹ for the original (Safonov, Limebeer, Chiang, Int. J. Control 50(6), 1989, sec. 3).
- ``normalize_d12_d21``: input/output transforms giving D12 = [0; I], D21 = [0, I] (orthogonal rotations of z
  and w keep every norm; the scalings of u and y go into the controller), as in the same paper and in
  Zhou, Doyle, Glover, *Robust and Optimal Control*, 1996, sec. 17.1.
- ``balance_states``: a diagonal state similarity (LAPACK gebal), which leaves the controller unchanged.
- ``diagonal_states`` (gebal of A alone) and ``schur_states`` (orthogonal similarity to the real Schur form of A):
  the other realizations ``hinfsyn`` retries the Riccati γ-iteration on when its answer contradicts itself.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..exceptions import ModelError
from ..systems import PlantPartition, balance_realization

__all__ = [
    "ControllerData",
    "Normalization",
    "balance_states",
    "diagonal_states",
    "normalize_d12_d21",
    "regularize",
    "remove_d22",
    "restore_d22",
    "schur_states",
]


@dataclass(frozen=True)
class ControllerData:
    """A controller as plain arrays (Ak, Bk, Ck, Dk), y → u."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def remove_d22(parts: PlantPartition) -> tuple[PlantPartition, np.ndarray]:
    """Return the plant with D22 = 0 and the D22 that ``restore_d22`` puts back."""
    return replace(parts, D22=np.zeros_like(parts.D22)), parts.D22.copy()


def restore_d22(K: ControllerData, D22: np.ndarray) -> ControllerData:
    """K = K̂ (I + D22 K̂)⁻¹ in state space, for a controller K̂ designed with D22 = 0.

    Raises
    ------
    ModelError
        If I + Dk D22 is singular (the loop-shifted interconnection is not well posed).
    """
    if not np.any(D22):
        return K
    loop = np.eye(K.D.shape[0]) + K.D @ D22
    if np.linalg.cond(loop) > 1e12:
        raise ModelError("the loop-shifted controller is not well posed: I + Dk·D22 is singular")
    M_C = np.linalg.solve(loop, K.C)
    M_D = np.linalg.solve(loop, K.D)
    return ControllerData(A=K.A - K.B @ D22 @ M_C, B=K.B - K.B @ D22 @ M_D, C=M_C, D=M_D)


@dataclass(frozen=True)
class Normalization:
    """u = Tu ũ, ỹ = Ty y: a controller K̃ for the normalized plant is K = Tu K̃ Ty on the original."""

    Tu: np.ndarray
    Ty: np.ndarray

    def restore(self, K: ControllerData) -> ControllerData:
        """Controller of the original plant from one of the normalized plant."""
        return ControllerData(A=K.A, B=K.B @ self.Ty, C=self.Tu @ K.C, D=self.Tu @ K.D @ self.Ty)


def normalize_d12_d21(parts: PlantPartition) -> tuple[PlantPartition, Normalization]:
    """Transform a plant with D12 of full column rank and D21 of full row rank to D12 = [0; I], D21 = [0, I].

    Returns
    -------
    normalized : PlantPartition
        Same channel counts; z rotated by Θ, w by Φ (orthogonal), u and y scaled.
    normalization : Normalization
        Maps a controller of ``normalized`` back to ``parts``.
    """
    m2, p2 = parts.n_u, parts.n_y
    U, s, Vt = np.linalg.svd(parts.D12)
    Tu = Vt.T / s[None, :m2]
    theta = np.vstack([U[:, m2:].T, U[:, :m2].T])
    U2, s2, V2t = np.linalg.svd(parts.D21)
    Ty = (U2 / s2[None, :p2]).T
    V2 = V2t.T
    phi = np.hstack([V2[:, p2:], V2[:, :p2]])
    normalized = PlantPartition(
        A=parts.A, B1=parts.B1 @ phi, B2=parts.B2 @ Tu, C1=theta @ parts.C1, C2=Ty @ parts.C2,
        D11=theta @ parts.D11 @ phi, D12=theta @ parts.D12 @ Tu, D21=Ty @ parts.D21 @ phi,
        D22=Ty @ parts.D22 @ Tu)
    return normalized, Normalization(Tu=Tu, Ty=Ty)


def balance_states(parts: PlantPartition) -> PlantPartition:
    """Diagonal state similarity balancing the square matrix [[A, B], [C, 0]] (the controller is unchanged).

    Balancing A alone is not enough for plants with a wide dynamic range: on the registered
    ``three_rrr_physical`` axis (poles −1000 … −0.007) the Riccati tests flipped between feasible and
    infeasible and Clarabel failed, while with B and C included both methods agree on γ_opt = 2.758.
    Only the state part of the scaling is applied, so channels (and norms) are untouched.
    """
    if parts.n_states == 0:
        return parts
    B = np.hstack([parts.B1, parts.B2])
    C = np.vstack([parts.C1, parts.C2])
    A, B, C, _ = balance_realization(parts.A, B, C)
    return replace(parts, A=A, B1=B[:, :parts.n_w], B2=B[:, parts.n_w:], C1=C[:parts.n_z], C2=C[parts.n_z:])


def _similarity(parts: PlantPartition, A: np.ndarray, left: np.ndarray, right: np.ndarray) -> PlantPartition:
    """The plant with state matrix ``A`` = left·A·right, B ← left·B and C ← C·right (right = left⁻¹)."""
    return replace(parts, A=A, B1=left @ parts.B1, B2=left @ parts.B2, C1=parts.C1 @ right, C2=parts.C2 @ right)


def diagonal_states(parts: PlantPartition) -> PlantPartition:
    """Diagonal state similarity balancing the row and column norms of A alone (LAPACK gebal, no permutation).

    The scale factors are powers of 2, so the similarity is exact. Channels and norms are untouched.
    """
    import scipy.linalg

    if parts.n_states == 0:
        return parts
    _, (scale, _) = scipy.linalg.matrix_balance(parts.A, permute=False, separate=True)
    return _similarity(parts, parts.A * (scale[None, :] / scale[:, None]), np.diag(1.0 / scale), np.diag(scale))


def schur_states(parts: PlantPartition) -> PlantPartition:
    """Orthogonal state similarity to the real Schur form of A (A ← ZᵀAZ, B ← ZᵀB, C ← CZ).

    Orthogonal, so it changes no norm of B, C or the Gramians; on the D-scaled S&P distillation plant of
    ``tests/data/distillation_dscaled_balanced.npz`` it is the realization on which the Riccati γ-iteration
    gives a self-consistent answer (see ``synthesis.hinfsyn``).
    """
    import scipy.linalg

    if parts.n_states == 0:
        return parts
    T, Z = scipy.linalg.schur(parts.A, output="real")
    return _similarity(parts, T, Z.T, Z)


def regularize(parts: PlantPartition, epsilon: float, d12: bool, d21: bool) -> PlantPartition:
    """Append outputs z_ε = ε u (if ``d12``) and inputs w_ε entering y as ε w_ε (if ``d21``).

    The original closed loop is a sub-block of the regularized one, so a controller achieving γ on the
    regularized plant achieves at most γ on the original.
    """
    A, B1, B2, C1, C2 = parts.A, parts.B1, parts.B2, parts.C1, parts.C2
    D11, D12, D21, D22 = parts.D11, parts.D12, parts.D21, parts.D22
    n, m2, p2 = parts.n_states, parts.n_u, parts.n_y
    if d12:
        C1 = np.vstack([C1, np.zeros((m2, n))])
        D11 = np.vstack([D11, np.zeros((m2, D11.shape[1]))])
        D12 = np.vstack([D12, epsilon * np.eye(m2)])
    if d21:
        B1 = np.hstack([B1, np.zeros((n, p2))])
        D11 = np.hstack([D11, np.zeros((D11.shape[0], p2))])
        D21 = np.hstack([D21, epsilon * np.eye(p2)])
    return PlantPartition(A=A, B1=B1, B2=B2, C1=C1, C2=C2, D11=D11, D12=D12, D21=D21, D22=D22)


def scale_performance(parts: PlantPartition, scale: float) -> PlantPartition:
    """The plant with its performance outputs divided by ``scale`` (C1, D11, D12 ← ·/scale).

    ‖F_l(P_s, K)‖∞ = ‖F_l(P, K)‖∞ / scale for every K, so the same controllers solve both problems and γ is
    mapped back by multiplying with ``scale``. With ``scale`` near γ_opt the LMIs are posed at γ ≈ 1, where
    the solvers' absolute tolerances mean the same as their relative ones (COMPleib's γ_opt range from
    1e-5 to 1e6).
    """
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be positive and finite, found {scale}")
    return replace(parts, C1=parts.C1 / scale, D11=parts.D11 / scale, D12=parts.D12 / scale)


def riccati_balanced_states(parts: PlantPartition, X: np.ndarray, Y: np.ndarray) -> PlantPartition:
    """State coordinates in which the Riccati solutions X∞ and Y∞ are equal and diagonal.

    With X = Lx Lxᵀ, Y = Ly Lyᵀ and Lxᵀ Ly = U Σ Vᵀ, T = Ly V Σ^-½ gives Tᵀ X T = T⁻¹ Y T⁻ᵀ = Σ (the balancing of
    Laub et al., IEEE TAC 32(2), 1987, applied to X∞, Y∞ instead of the Gramians); a relative 1e-12·I is added
    to semidefinite X, Y. The LMI variables of ``lmi.py`` are of the size of X∞⁻¹, Y∞⁻¹ near γ_opt, so in these
    coordinates neither grows far beyond the other where the optimum makes ‖X∞‖ large (S&P Example 2.11:
    Clarabel's LMI fails or stalls in most random orthogonal coordinates, and is within 0.35 % of the Riccati
    γ in all ten after this transform).
    """
    n = parts.n_states
    if n == 0:
        return parts
    eps = 1e-12 * max(np.linalg.norm(X, 2), np.linalg.norm(Y, 2), 1.0)
    Lx = np.linalg.cholesky((X + X.T) / 2 + eps * np.eye(n))
    Ly = np.linalg.cholesky((Y + Y.T) / 2 + eps * np.eye(n))
    U, sv, Vt = np.linalg.svd(Lx.T @ Ly)
    T = Ly @ Vt.T / np.sqrt(sv)[None, :]
    T_inv = (U / np.sqrt(sv)[None, :]).T @ Lx.T
    return _similarity(parts, T_inv @ parts.A @ T, T_inv, T)
