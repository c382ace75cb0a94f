"""An uncertain generalized plant turned into what μ-synthesis takes: (P, blocks), the performance block added.

MATLAB's ``musyn(P, nmeas, ncont)`` takes an uncertain plant and builds the block structure itself; this is
that step. The plant ``P_unc`` has inputs [w; u] and outputs [z; y] (performance channels w, z, controller
channels last) and depends on named uncertain elements. ``UncertainSystem.to_lft`` pulls them out
(inputs [w_Δ; w; u], outputs [z_Δ; z; y], one block per element, in order of first appearance); robust
performance adds one full complex block Δ_p: z → w, of size n_w × n_z, last (Zhou, Doyle, Glover 1996,
Thm. 11.9: robust performance ⇔ μ_Δ̂(N) < 1 with Δ̂ = diag(Δ, Δ_p)).
"""

from __future__ import annotations

from ..blocks import Block, BlockStructure
from ..exceptions import DimensionError

__all__ = ["synthesis_plant"]


def synthesis_plant(P_unc, n_meas: int, n_con: int, performance: bool = True):
    """The generalized plant and block structure of an uncertain plant, for ``musyn``.

    Parameters
    ----------
    P_unc : mu_opt.UncertainSystem
        Inputs [w; u], outputs [z; y]; its uncertain elements become the first blocks.
    n_meas, n_con : int
        Number of measurements y (last outputs) and controls u (last inputs).
    performance : bool
        Append the full performance block Δ_p (n_w × n_z); ``False`` for robust stability only (then the
        plant must have no performance channels).

    Returns
    -------
    P : control.StateSpace
        Inputs [w_Δ; w; u], outputs [z_Δ; z; y].
    blocks : BlockStructure
        The uncertainty blocks, then Δ_p.
    names : tuple of str
        Element name per block (``"performance"`` for Δ_p).

    Raises
    ------
    DimensionError
        If ``n_meas``/``n_con`` leave no room for the channels, or the performance channels are one-sided.

    Examples
    --------
    A first-order plant ẋ = −k x + u with k = 2 ± 30 %, z = x + w, y = −(x + w):

    >>> from mu_opt import UncertainReal, from_function
    >>> k = UncertainReal("k", 2.0, percent=30)
    >>> P_unc = from_function(lambda v: ([[-v["k"]]], [[0.0, 1.0]], [[1.0], [-1.0]], [[1.0, 0.0], [-1.0, 0.0]]),
    ...                       [k])
    >>> P, blocks, names = synthesis_plant(P_unc, 1, 1)
    >>> blocks.to_matlab().tolist(), names
    ([[-1, 0], [1, 1]], ('k', 'performance'))
    """
    P, blocks, names = P_unc.to_lft()
    n_z_delta, n_w_delta = blocks.matrix_shape
    n_z = P.noutputs - n_z_delta - n_meas
    n_w = P.ninputs - n_w_delta - n_con
    if n_meas < 0 or n_con < 0 or n_z < 0 or n_w < 0:
        raise DimensionError(f"n_meas={n_meas}, n_con={n_con} do not fit the uncertain plant: it has "
                             f"{P.noutputs - n_z_delta} outputs and {P.ninputs - n_w_delta} inputs besides the "
                             f"uncertainty channels")
    if not performance:
        if n_z or n_w:
            raise DimensionError(f"performance=False but the plant has {n_w} performance inputs and {n_z} "
                                 f"performance outputs")
        return P, blocks, names
    if (n_z == 0) != (n_w == 0):
        raise DimensionError(f"a performance block needs both performance inputs and outputs; found {n_w} inputs "
                             f"and {n_z} outputs (besides uncertainty and controller channels)")
    if n_z == 0:
        return P, blocks, names
    return P, BlockStructure(blocks.blocks + (Block.full(n_w, n_z),)), names + ("performance",)

