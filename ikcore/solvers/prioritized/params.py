"""The multi-goal solver's parameters and its iteration state — the data of a prioritized solve.

* :class:`PrioritizedParams` (registry key ``"prioritized"``: strict priority levels) and
  :class:`WeightedParams` (``"weighted"``: one weighted level for every soft goal) — the sliders
  of the viewer's solver panel; what each one does is described with the rule that reads it
  (:mod:`ikcore.solvers.prioritized.rule`);
* :class:`PrioritizedState` — everything one iteration needs (``q`` (nq,), the stacked errors
  ``e`` (m,), the Jacobian once computed, the damping per level, the bounds of this solve, the
  trace), immutable: :func:`~ikcore.solvers.prioritized.rule.step` returns a new one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ...errors import InputError
from ...kinematics import Kinematics
from ...problem import Status
from ..base import SolverParams, param

__all__ = ["PrioritizedParams", "PrioritizedState", "WeightedParams"]

Array = NDArray[np.float64]

_MODES = ("priority", "weighted")


@dataclass(frozen=True)
class PrioritizedParams(SolverParams):
    """Settings of the multi-goal solver (registry key ``"prioritized"``); defaults suit the humanoid.

    ``mode="priority"`` honours ``Goal.priority`` strictly; ``"weighted"`` blends all soft goals
    by weight (hard goals still come first). See the module docstring for the maths.
    """

    mode: str = param("priority", choices=_MODES, help="strict priority levels, or one weighted level")
    damping: float = param(1e-2, min=1e-9, max=10.0, log=True, help="initial λ of every level (m or rad)")
    min_damping: float = param(1e-6, min=1e-12, max=10.0, log=True, help="damping floor λ_min (m or rad)")
    max_damping: float = param(
        1e4, min=1e-3, max=1e8, log=True, help="λ above which a level counts as settled (m or rad)"
    )
    sv_tol: float = param(
        1e-6, min=1e-12, max=0.1, log=True, help="σ below which a direction stays free for lower levels"
    )
    max_step: float = param(0.5, min=1e-6, max=10.0, help="largest |dq|_∞ per iteration (rad / m)")
    step_tol: float = param(
        1e-10, min=1e-15, max=1e-2, log=True, help="settled when |dq|_∞ is below (rad / m)"
    )
    constraint_tol: float = param(
        2e-7, min=1e-12, max=1e-2, log=True, help="hard goals are polished to this residual (m / rad)"
    )
    reuse_jacobian: float = param(
        0.05,
        min=0.0,
        max=1.0,
        help="polishing: after a step with |dq|_∞ below this, reuse J once (0 = never)",
    )
    stationary_tol: float = param(
        0.0,
        min=0.0,
        max=0.1,
        help="settled once every unmet level's relative gradient is below this (0 = off; the viewer's "
        "humanoid uses 1e-3)",
    )
    feasible_trials: bool = param(
        False,
        help="project every trial point back onto the hard goals before judging it (hard goals held "
        "at every iterate; the viewer's humanoid uses it)",
    )
    stall_patience: int = param(
        10, min=1, max=1000, integer=True, help="settled after this many iterations without progress"
    )
    null_space_tol: float = param(
        1e-4, min=1e-12, max=1.0, log=True, help="with a posture term: stop once its step is below (rad / m)"
    )
    limit_avoidance: float = param(
        0.0, min=0.0, max=1.0, help="gain of the null-space joint-limit avoidance gradient (0 = off)"
    )
    reference_weight: float = param(
        0.0,
        min=0.0,
        max=1.0,
        help="null-space pull towards the reference pose (previous frame), per iteration",
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.min_damping > self.max_damping:
            raise InputError(
                f"{type(self).__name__}.min_damping={self.min_damping} exceeds max_damping={self.max_damping}"
            )


@dataclass(frozen=True)
class WeightedParams(PrioritizedParams):
    """The same solver blending every soft goal by weight (registry key ``"weighted"``)."""

    mode: str = param("weighted", choices=_MODES, help="strict priority levels, or one weighted level")


@dataclass(frozen=True, eq=False)
class PrioritizedState:
    """Everything one iteration needs; :func:`step` returns a new state (the old one is untouched).

    ``q`` (nq,) the current iterate; ``e`` (m,) its stacked goal errors (order of
    ``problem.goals``); ``J`` (m, nq) their Jacobian once computed (None until an iteration needs
    it); ``damping`` (L,) λ per level; ``done`` is the final :class:`Status` once the solve has
    ended (None while running); ``lower`` / ``upper`` (nq,) the bounds of this solve.
    """

    q: Array
    e: Array
    J: Array | None
    damping: Array
    lower: Array
    upper: Array
    reference: Array
    iteration: int = 0
    done: Status | None = None
    last_step: float = 0.0
    stall: int = 0
    """consecutive iterations without progress (rejected, or every level's error changed by less
    than 1e-12 relatively)."""
    posture_scale: float = 1.0
    started: float = 0.0
    tracing: bool = False
    trace_error: tuple[float, ...] = ()
    trace_q: tuple[Array, ...] = ()
    trace_step: tuple[float, ...] = ()
    trace_damping: tuple[float, ...] = ()
    _kin: Kinematics | None = field(default=None, repr=False)
    _J_prev: Array | None = field(default=None, repr=False)
    """the Jacobian of the previous iterate (chord step: reused after a small accepted step)."""
    _J_reused: bool = False
    _targets: tuple | None = field(default=None, repr=False)


_STATE_FIELDS = frozenset(PrioritizedState.__dataclass_fields__)


def _evolve(state: PrioritizedState, **changes: object) -> PrioritizedState:
    """``dataclasses.replace(state, **changes)`` without the generated ``__init__``'s per-field
    frozen assignments (~10 µs for the state's 20 fields; an iteration makes several): a copy of
    the instance's fields with ``changes`` applied. Unknown names raise ``TypeError`` as
    ``replace`` does; the state has no ``__post_init__`` to run."""
    if not changes.keys() <= _STATE_FIELDS:
        raise TypeError(f"PrioritizedState has no field {sorted(changes.keys() - _STATE_FIELDS)[0]!r}")
    new = object.__new__(PrioritizedState)
    d = new.__dict__
    d.update(state.__dict__)
    d.update(changes)
    return new
