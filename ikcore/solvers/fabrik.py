"""FABRIK — forward and backward reaching IK (Aristidou & Lasenby 2011): planar and spatial chains.

:class:`FABRIKMethod` (one iteration = one backward and one forward pass) picks the chain form of
a solve (``_chain``) and runs its passes:

* planar chains (revolute joints with parallel axes: the 2-link arm, the 3-link arm and the n-link
  planar chains): :mod:`.fabrik_planar`, FABRIK on complex in-plane points, limits clamped in the
  forward pass;
* spatial serial chains of revolute and ball joints (the tentacle, the ball arm, the Panda, the
  UR5): :mod:`.fabrik_spatial`, the paper's constrained FABRIK plus a site term.

Each pass is coded once, compiled (:mod:`ikcore.compiled._fabrik`, compiled on the first FABRIK
solve or by ``python -m ikcore.compiled --warm``), and runs every active problem of a batch in one
call; a single solve and the step mode are a batch of one, so
:func:`~ikcore.solvers.drivers.batch_solve` gives what solving the elements one by one gives.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ..errors import SolverError
from ..problem import GoalKind
from .analytic import planar_geometry
from .base import SolverParams, param
from .fabrik_planar import _Chain, _pass, _plane_targets
from .fabrik_spatial import _Spatial, _spatial_chain, _spatial_pass, _spatial_targets
from .loop import Context, IterState, Method

__all__ = ["FABRIKMethod", "FABRIKParams"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FABRIKParams(SolverParams):
    """FABRIK on a planar or spatial chain of revolute / ball joints (one position goal)."""

    stall_tol: float = param(1e-7, min=0.0, max=0.1, log=True, help="relative decrease that counts as none")
    stall_patience: int = param(
        10, min=1, max=1_000_000, integer=True, help="passes without progress before stopping"
    )
    grad_tol: float = param(
        1e-2, min=0.0, max=0.5, log=True, help="relative gradient below which a stall means: unreachable"
    )
    site_weight: float = param(
        1.0,
        min=0.0,
        max=100.0,
        help="spatial chains: weight of the site against the link in each joint's fit (0: the paper's)",
    )


def _chain(ctx: Context) -> _Chain | _Spatial:
    """The solve's :class:`_Chain` (planar) or :class:`_Spatial` chain (cached on the context);
    SolverError if FABRIK does not apply."""
    cache = ctx.scratch.get("fabrik_chain")
    if cache is not None:
        return cache
    sel = ctx.problem.single_site()
    if sel is None or sel[1] is not GoalKind.POSITION:
        raise SolverError(
            f"FABRIK needs one position goal (model {ctx.problem.model.name!r}); use 'ccd' or 'lm' "
            "for orientation, pose or several goals"
        )
    geo = planar_geometry(ctx.problem.model, sel[0])
    if geo is None or ctx.problem.model.nq != len(geo.lengths):
        sp = _spatial_chain(ctx, sel[0])
        ctx.scratch["fabrik_chain"] = sp
        return sp
    idx = np.asarray(geo.qidx, dtype=np.int64)
    G = np.stack(
        [geo.lengths, geo.psi, np.where(geo.sign > 0, 1.0, -1.0), ctx.lo[idx], ctx.hi[idx], ctx.free[idx]]
    )
    ch = _Chain(
        G=np.ascontiguousarray(G, dtype=float),
        qidx=idx,
        plane=np.array([geo.origin, geo.ex, geo.ey], dtype=float),
    )
    ctx.scratch["fabrik_chain"] = ch
    return ch


class FABRIKMethod(Method):
    """FABRIK as an iterative method: one iteration = one backward and one forward pass.

    :meth:`propose` runs the passes for every active problem of the batch at once; a single
    solve and the step mode are a batch of one, so they run the same code.
    """

    key: ClassVar[str] = "fabrik"

    def propose(self, ctx: Context, W: IterState) -> tuple[Array, Array]:
        """``(q' − q, NaN)`` per problem, q' = one pass of W.q (b, nq): :func:`.fabrik_planar._pass`
        or :func:`.fabrik_spatial._spatial_pass`."""
        ch = _chain(ctx)
        Q = W.q
        b = Q.shape[0]
        if isinstance(ch, _Spatial):
            ws = float(ctx.params.site_weight)  # type: ignore[attr-defined]
            Qn = _spatial_pass(ch, Q, _spatial_targets(ctx, W.rows), ws)
            return Qn - Q, _NAN_1 if b == 1 else np.full(b, np.nan)
        T = _plane_targets(ctx, ch, W.rows)
        return _pass(ch, Q, T) - Q, _NAN_1 if b == 1 else np.full(b, np.nan)


_NAN_1 = np.full(1, np.nan)
_NAN_1.flags.writeable = False
