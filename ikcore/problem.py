"""IK problems and results: goals, the problem, the status of a solve and its report.

A :class:`Problem` is a model plus one or more :class:`Goal`\\ s, whether joint limits apply,
tolerances and an iteration / time budget. Every solver takes a problem and a start
configuration and returns a :class:`SolveResult` whose :class:`Status` tells honestly what
happened. (One module, ~660 lines, kept whole: what goes into a solve and what comes out are one
public API — a student's solver file imports ``Problem``, ``SolveResult``, ``Status`` and
``Trace`` from here, as ``assets/examples/student_transpose.py`` does.)

Goal error conventions (``e = desired − current``, so a step ``dq = J⁺ e`` reduces it):

============== ===== ====================================================================
kind           rows  error e and Jacobian J (rows of the site's geometric Jacobian ``[v; ω]``)
============== ===== ====================================================================
position       3     ``p_target − p_site``;                 J = J_v
orientation    3     ``log(R_target R_siteᵀ)`` (world);     J = J_ω
pose           6     both, linear first;                    J = [J_v; J_ω]
com            3/2   ``c_target − c`` (``axes="xy"`` = ground projection, ``"z"`` = height)
loop           3/6   ``p_b − p_a`` (+ ``log(R_b R_aᵀ)``);   J = J_a − J_b (site a must meet b)
============== ===== ====================================================================

Priorities: level 0 is the highest. Solvers that support strict priorities pursue level k only
in the null space of levels < k; weights blend goals within a level. ``hard`` goals (foot plants,
loop closures) are constraints: reported unmet if their residual exceeds the tolerance.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InputError
from .kinematics import Kinematics
from .model import Model

__all__ = [
    "Deferred",
    "Goal",
    "GoalKind",
    "GoalReport",
    "Key",
    "Problem",
    "SolveResult",
    "Status",
    "Trace",
    "com_goal",
    "foot_plant",
    "goal_reports",
    "goal_residuals",
    "loop_closure",
    "orientation_goal",
    "pose_goal",
    "position_goal",
    "stack_goals",
]

Array = NDArray[np.float64]


class GoalKind(StrEnum):
    """What a goal constrains."""

    POSITION = "position"
    ORIENTATION = "orientation"
    POSE = "pose"
    COM = "com"
    LOOP = "loop"


#: the kinds as module constants (an enum member read through its class costs ~0.3 µs in
#: Python 3.11: the per-solve paths compare against these)
_POSITION, _ORIENTATION, _POSE, _COM = GoalKind.POSITION, GoalKind.ORIENTATION, GoalKind.POSE, GoalKind.COM

_AXES = {"xyz": (0, 1, 2), "xy": (0, 1), "z": (2,), "x": (0,), "y": (1,), "xz": (0, 2)}


class Key(tuple):
    """A tuple that hashes once: a cache key built once and looked up on every solve (a
    problem's :attr:`Problem.structure`, a parameters object's ``identity``). Equal to, and
    hashed as, the plain tuple; pickled as one (a hash of strings differs between processes)."""

    def __new__(cls, items: tuple) -> Key:
        k = tuple.__new__(cls, items)
        k._hash = tuple.__hash__(k)
        return k

    def __hash__(self) -> int:
        return self._hash

    def __reduce__(self) -> tuple:
        return Key, (tuple(self),)


@dataclass(frozen=True, eq=False)
class Goal:
    """One goal. Build with :func:`position_goal`, :func:`pose_goal`, :func:`com_goal`, ...

    ``target`` is (3,) for position / com goals (unused entries of com axes ignored), (3, 3) for
    orientation, (4, 4) for pose; loop goals have no target (site ``site`` meets ``other_site``;
    ``T_offset`` optionally, not yet used, keeps it general).
    """

    kind: GoalKind
    site: str | None = None
    target: Array = field(default_factory=lambda: np.zeros(3))
    other_site: str | None = None
    axes: str = "xyz"
    loop_pose: bool = False
    weight: float = 1.0
    priority: int = 1
    hard: bool = False
    name: str = ""

    @property
    def rows(self) -> int:
        """Number of error rows this goal contributes."""
        if self.kind is GoalKind.POSE:
            return 6
        if self.kind is GoalKind.COM:
            return len(_AXES[self.axes])
        if self.kind is GoalKind.LOOP:
            return 6 if self.loop_pose else 3
        return 3

    @functools.cached_property
    def label(self) -> str:
        """A readable name: the given one, else kind and site (kept: every result reports it;
        :meth:`with_target` copies it along, the fields it depends on being the same)."""
        if self.name:
            return self.name
        if self.kind is GoalKind.COM:
            return f"com({self.axes})"
        if self.kind is GoalKind.LOOP:
            return f"loop({self.site}~{self.other_site})"
        return f"{self.kind.value}({self.site})"

    @functools.cached_property
    def structure(self) -> tuple:
        """``(kind, site, other_site, axes, loop_pose, weight)``: what a solver's layout of this
        goal depends on (everything but the target, priority and name); kept, and copied along
        by :meth:`with_target`."""
        return (self.kind, self.site, self.other_site, self.axes, self.loop_pose, self.weight)

    @property
    def has_position(self) -> bool:
        """True when some rows are lengths (metres) rather than angles."""
        return self.kind is not GoalKind.ORIENTATION

    @property
    def has_orientation(self) -> bool:
        """True when some rows are angles (radians)."""
        return (
            self.kind is GoalKind.ORIENTATION
            or self.kind is GoalKind.POSE
            or (self.kind is GoalKind.LOOP and self.loop_pose)
        )

    def with_target(self, target: ArrayLike) -> Goal:
        """The same goal with a new target (validated like the original).

        Only the target is checked again (shape, finite, a rotation for orientation / pose
        goals): every other field is this goal's, validated when it was built. This runs every
        frame of a drag, so it costs a few microseconds (a copy of the fields, no dataclass
        ``__init__``)."""
        t = _checked_target(self, np.array(target, dtype=float))
        t.setflags(write=False)
        mine = self.__dict__
        if "structure" not in mine:  # (made once, then every moved copy carries them)
            self.structure  # noqa: B018
            self.label  # noqa: B018
        g = object.__new__(Goal)
        d = g.__dict__
        # every field, and the kept values, which do not depend on the target (only
        # _GOAL_KEPT's are ever kept on a goal: tests/ikcore/test_lean_calls.py)
        d.update(mine)
        d["target"] = t
        return g


#: What a goal's ``__dict__`` holds, and :meth:`Goal.with_target` copies: every field, and the
#: kept (cached) values that do not depend on the target.
_GOAL_KEPT = (*(f.name for f in dataclasses.fields(Goal)), "label", "structure")


def _finite(a: Array, what: str) -> Array:
    if not np.isfinite(a).all():
        raise InputError(f"{what} is not finite: {np.asarray(a).tolist()}; give finite numbers")
    return a


def _rotation_ok(R: list[list[float]]) -> bool:
    """``R Rᵀ = I`` within ``np.allclose(…, atol=1e-6)`` (1e-6 off the diagonal, 1.1e-5 on it)
    and ``det R ≥ 0``, R as nested lists of Python floats (:func:`_rotation_ok9`)."""
    (a, b, c), (d, e, f), (g, h, i) = R
    return _rotation_ok9(a, b, c, d, e, f, g, h, i)


def _rotation_ok9(a: float, b: float, c: float, d: float, e: float, f: float, g: float, h: float,
                  i: float) -> bool:  # fmt: skip
    """:func:`_rotation_ok` of the rows (a, b, c), (d, e, f), (g, h, i), unrolled: a goal's target
    is validated every time it moves (each frame of a drag), and the numpy form of this test
    cost ~60 µs. A NaN or infinite entry fails it (every comparison with NaN is False)."""
    return (
        abs(a * a + b * b + c * c - 1.0) <= 1.1e-5
        and abs(d * d + e * e + f * f - 1.0) <= 1.1e-5
        and abs(g * g + h * h + i * i - 1.0) <= 1.1e-5
        and abs(a * d + b * e + c * f) <= 1e-6
        and abs(a * g + b * h + c * i) <= 1e-6
        and abs(d * g + e * h + f * i) <= 1e-6
        and a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) >= 0.0
    )


def _checked_target(g: Goal, t: Array) -> Array:
    """The target ``t`` (a float array) of goal ``g``'s kind, checked: its shape, finite
    entries, and for orientation / pose goals a rotation (``R Rᵀ = I``, det +1). An orientation
    goal given a 4×4 transform keeps its rotation block. Raises :class:`InputError` naming the
    goal.

    A valid target of the usual shape (a drag's, every frame) passes in Python floats from one
    ``tolist`` (~2 µs): a rotation block that passes :func:`_rotation_ok9` is finite, and a finite
    sum of the other entries means they are; anything else (a bad target, or finite entries
    whose sum overflows) takes the full check, which names what is wrong."""
    kind = g.kind
    shape = t.shape
    if kind is _POSE and shape == (4, 4):
        (a, b, c, x), (d, e, f, y), (g_, h, i, z), (u, v, w, s) = t.tolist()
        if _rotation_ok9(a, b, c, d, e, f, g_, h, i) and math.isfinite(x + y + z + u + v + w + s):
            return t
    elif (kind is _POSITION or kind is _COM) and shape == (3,):
        x, y, z = t.tolist()
        if math.isfinite(x + y + z):
            return t
    elif kind is _ORIENTATION and shape == (3, 3):
        (a, b, c), (d, e, f), (g_, h, i) = t.tolist()
        if _rotation_ok9(a, b, c, d, e, f, g_, h, i):
            return t
    return _checked_target_fully(g, t)


def _checked_target_fully(g: Goal, t: Array) -> Array:
    """:func:`_checked_target` test by test, in the order of the errors it raises."""
    kind = g.kind
    if kind is GoalKind.POSE:
        if t.shape != (4, 4):
            raise InputError(f"goal {g.label!r}: target must be a transform of shape (4, 4), got {t.shape}")
    elif kind is GoalKind.POSITION or kind is GoalKind.COM:
        if t.shape != (3,):
            raise InputError(f"goal {g.label!r}: target must be a point of shape (3,), got {t.shape}")
    elif kind is GoalKind.ORIENTATION:
        if t.shape == (4, 4):
            t = t[:3, :3]
        if t.shape != (3, 3):
            raise InputError(f"goal {g.label!r}: target must be a rotation of shape (3, 3), got {t.shape}")
    if not np.isfinite(t).all():
        _finite(t, f"goal {g.label!r}: target")
    if kind is GoalKind.POSE or kind is GoalKind.ORIENTATION:
        if not _rotation_ok(t[:3, :3].tolist()):
            raise InputError(f"goal {g.label!r}: target rotation is not orthonormal with det +1")
    return t


def _validated(g: Goal) -> Goal:
    t = _checked_target(g, np.asarray(g.target, dtype=float))
    if not (math.isfinite(g.weight) and g.weight > 0):
        raise InputError(f"goal {g.label!r}: weight {g.weight!r} must be a finite number > 0")
    if g.kind is GoalKind.COM and g.axes not in _AXES:
        raise InputError(f"goal {g.label!r}: axes {g.axes!r} invalid; valid: {', '.join(_AXES)}")
    if g.kind is not GoalKind.COM and not g.site:
        raise InputError(f"goal {g.label!r}: needs a site")
    if g.kind is GoalKind.LOOP and not g.other_site:
        raise InputError(f"goal {g.label!r}: a loop closure needs other_site")
    if int(g.priority) < 0:
        raise InputError(f"goal {g.label!r}: priority {g.priority} must be >= 0 (0 is the highest)")
    t = t.copy()
    t.flags.writeable = False
    object.__setattr__(g, "target", t)
    return g


def position_goal(
    site: str, target: ArrayLike, *, weight: float = 1.0, priority: int = 1, name: str = ""
) -> Goal:
    """Put a site's origin at a point (m)."""
    return _validated(
        Goal(GoalKind.POSITION, site, np.asarray(target, float), weight=weight, priority=priority, name=name)
    )


def orientation_goal(
    site: str, R_target: ArrayLike, *, weight: float = 1.0, priority: int = 1, name: str = ""
) -> Goal:
    """Give a site's frame a world orientation."""
    return _validated(
        Goal(
            GoalKind.ORIENTATION,
            site,
            np.asarray(R_target, float),
            weight=weight,
            priority=priority,
            name=name,
        )
    )


def pose_goal(
    site: str, T_target: ArrayLike, *, weight: float = 1.0, priority: int = 1, name: str = ""
) -> Goal:
    """Give a site's frame a full world pose (4×4)."""
    return _validated(
        Goal(GoalKind.POSE, site, np.asarray(T_target, float), weight=weight, priority=priority, name=name)
    )


def foot_plant(site: str, T_world: ArrayLike, *, name: str = "") -> Goal:
    """A hard constraint pinning a site's pose, at the top priority (it never slides)."""
    return _validated(Goal(GoalKind.POSE, site, np.asarray(T_world, float), priority=0, hard=True, name=name))


def com_goal(
    target: ArrayLike, *, axes: str = "xyz", weight: float = 1.0, priority: int = 1, name: str = ""
) -> Goal:
    """Put the centre of mass on a point; ``axes="xy"`` constrains only its ground projection."""
    return _validated(
        Goal(
            GoalKind.COM,
            None,
            np.asarray(target, float),
            axes=axes,
            weight=weight,
            priority=priority,
            name=name,
        )
    )


def loop_closure(site_a: str, site_b: str, *, pose: bool = False, name: str = "") -> Goal:
    """A hard constraint: site a coincides with site b (position, or full pose)."""
    return _validated(
        Goal(
            GoalKind.LOOP,
            site_a,
            np.zeros(3),
            other_site=site_b,
            loop_pose=pose,
            priority=0,
            hard=True,
            name=name,
        )
    )


class Status(StrEnum):
    """How a solve ended. Only CONVERGED means every goal is within tolerance."""

    CONVERGED = "converged"
    MAX_ITERATIONS = "max_iterations"
    STALLED = "stalled"
    UNREACHABLE = "unreachable"
    DIVERGED = "diverged"
    TIME_BUDGET = "time_budget"

    @property
    def ok(self) -> bool:
        """True only for CONVERGED."""
        return self is Status.CONVERGED


@dataclass(frozen=True)
class Problem:
    """A model, its goals and the solve settings. Immutable; validated on construction.

    ``tol_position`` (m) and ``tol_orientation`` (rad) decide "converged": every goal's position
    residual norm ≤ tol_position and orientation residual norm ≤ tol_orientation.
    ``rest_weight`` > 0 pulls towards ``model.rest`` in the null space of the goals (a prior on
    good configurations). ``locked`` lists q indices that must not move.
    """

    model: Model
    goals: tuple[Goal, ...]
    use_limits: bool = True
    tol_position: float = 1e-4
    tol_orientation: float = 1e-3
    max_iterations: int = 200
    time_budget: float | None = None
    rest_weight: float = 0.0
    locked: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        goals = tuple(self.goals)
        object.__setattr__(self, "goals", goals)
        if not goals:
            raise InputError("a problem needs at least one goal")
        for g in goals:
            if not isinstance(g, Goal):
                raise InputError(
                    f"goals must be Goal objects (use position_goal(...)), got {type(g).__name__}"
                )
            for s in (g.site, g.other_site):
                if s is not None:
                    self.model.site_index(s)  # raises UnknownNameError listing valid sites
        # the site names (and None) checked against this model: goals on them need no check
        # again (with_goals, every frame of a drag)
        object.__setattr__(self, "_valid_sites", frozenset(s for g in goals for s in (g.site, g.other_site)))
        for name, v in (("tol_position", self.tol_position), ("tol_orientation", self.tol_orientation)):
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be a finite number > 0, got {v!r}")
        if int(self.max_iterations) < 1:
            raise InputError(f"max_iterations must be >= 1, got {self.max_iterations}")
        if self.time_budget is not None and not (self.time_budget > 0):
            raise InputError(f"time_budget must be > 0 seconds or None, got {self.time_budget!r}")
        if not (math.isfinite(self.rest_weight) and self.rest_weight >= 0):
            raise InputError(f"rest_weight must be finite and >= 0, got {self.rest_weight!r}")
        for k in self.locked:
            if not 0 <= int(k) < self.model.nq:
                raise InputError(f"locked index {k} out of range 0..{self.model.nq - 1}")

    @property
    def rows(self) -> int:
        """Total number of error rows over all goals."""
        return sum(g.rows for g in self.goals)

    @property
    def lower(self) -> Array:
        """Effective lower bounds (−inf when limits are off)."""
        return self.model.lower if self.use_limits else np.full(self.model.nq, -np.inf)

    @property
    def upper(self) -> Array:
        """Effective upper bounds (+inf when limits are off)."""
        return self.model.upper if self.use_limits else np.full(self.model.nq, np.inf)

    def with_goals(self, goals: tuple[Goal, ...] | list[Goal]) -> Problem:
        """The same settings with other goals.

        Goals on the sites this problem's goals already name (a drag's moved target) need no
        new check of the settings or the site names: the problem is copied with them (a few
        microseconds, every frame of a drag); any other goals go through the full validation."""
        goals = tuple(goals)
        mine = self.__dict__
        known = mine["_valid_sites"]
        old = self.goals
        same = len(old) == len(goals)  # every goal keeps its structure: so does the problem
        for i, g in enumerate(goals):
            if type(g) is not Goal or g.site not in known or g.other_site not in known:
                break
            if same and g.structure is not old[i].structure and g.structure != old[i].structure:
                same = False
        else:
            if goals:
                if same and "structure" not in mine:  # (made once, then carried along)
                    self.structure  # noqa: B018
                out = object.__new__(Problem)
                d = out.__dict__
                d.update(mine)  # the fields, _valid_sites (the same model's names), structure
                d["goals"] = goals
                if not same:
                    d.pop("structure", None)
                return out
        return Problem(**{k: self.__dict__[k] for k in _PROBLEM_FIELDS}, goals=goals)

    @functools.cached_property
    def structure(self) -> Key:
        """``(each goal's structure, tol_position, tol_orientation, use_limits, locked,
        rest_weight)``: everything of the problem but the model and the targets — what a solve's
        context is kept by (:meth:`ikcore.solvers.loop.Context.make`). Made once; carried along by
        :meth:`with_goals` while every goal keeps its structure (a drag's moved target)."""
        return Key(
            (
                tuple([g.structure for g in self.goals]),
                self.tol_position,
                self.tol_orientation,
                self.use_limits,
                tuple(self.locked),
                self.rest_weight,
            )
        )

    def single_site(self) -> tuple[int, GoalKind] | None:
        """(site index, kind) when the problem is one position / orientation / pose goal."""
        if len(self.goals) == 1 and self.goals[0].kind in (
            GoalKind.POSITION,
            GoalKind.ORIENTATION,
            GoalKind.POSE,
        ):
            g = self.goals[0]
            return self.model.site_index(g.site), g.kind  # type: ignore[arg-type]
        return None


_PROBLEM_FIELDS = tuple(f.name for f in dataclasses.fields(Problem) if f.name != "goals")


@dataclass(frozen=True)
class GoalReport:
    """Per-goal outcome: the "why did it not reach" panel reads these."""

    name: str
    kind: GoalKind
    priority: int
    met: bool
    position_residual: float
    """norm of the length rows (m); 0 for orientation-only goals."""
    orientation_residual: float
    """norm of the angle rows (rad); 0 for goals without orientation."""
    hard: bool = False
    level: int = -1
    """priority level the solver pursued the goal at (0 = highest); −1 if the solver has none."""
    reason: str = ""
    """why an unmet goal stopped (e.g. "blocked by higher-priority goal(s): ..."); "" if met."""


def goal_reports(
    problem: Problem,
    pos: ArrayLike,
    ori: ArrayLike,
    *,
    levels: Sequence[int] | None = None,
    reasons: Sequence[str] | None = None,
) -> tuple[GoalReport, ...]:
    """One :class:`GoalReport` per goal of ``problem`` from its position residuals (m) and
    orientation residuals (rad), (G,) each: met when both are within the problem's tolerances.
    ``levels`` (G,): the priority level each goal was pursued at (default −1: none);
    ``reasons`` (G,): why each goal stopped, reported for the unmet ones."""
    pl = pos if type(pos) is list else np.asarray(pos, dtype=float).tolist()
    ol = ori if type(ori) is list else np.asarray(ori, dtype=float).tolist()
    tp, to = problem.tol_position, problem.tol_orientation
    out = []
    for i, g in enumerate(problem.goals):
        met = pl[i] <= tp and ol[i] <= to
        # every solve reports its goals: built without the dataclass __init__ (a frozen one
        # sets each field through object.__setattr__), every field given
        r = object.__new__(GoalReport)
        r.__dict__.update(
            name=g.label, kind=g.kind, priority=int(g.priority), met=met, position_residual=float(pl[i]),
            orientation_residual=float(ol[i]), hard=g.hard, level=-1 if levels is None else int(levels[i]),
            reason="" if met or reasons is None else reasons[i],
        )  # fmt: skip
        out.append(r)
    return tuple(out)


@dataclass(frozen=True)
class Trace:
    """Per-iteration record of a solve (row 0 = the start). Shapes: (k,) or (k, ·)."""

    error: Array
    """(k,) total error norm (position residuals in m + orientation residuals in rad)."""
    q: Array
    """(k, nq) configuration after each iteration."""
    step: Array
    """(k,) norm of the joint step taken (rad / m); 0 at the start."""
    damping: Array
    """(k,) damping λ (or step size for the transpose method) used; NaN where not applicable."""
    singular_values: Array | None = None
    """(k, m) singular values of the Jacobian at each iterate, when recorded."""


@dataclass(frozen=True)
class SolveResult:
    """What a solve produced. ``status`` is honest: see :class:`Status`."""

    q: Array
    """(nq,) final configuration (within limits when the problem uses them)."""
    status: Status
    position_error: float
    """largest position residual over goals (m)."""
    orientation_error: float
    """largest orientation residual over goals (rad)."""
    iterations: int
    wall_time: float
    """seconds."""
    active_limits: NDArray[np.bool_]
    """(nq,) True where q sits on a limit (made when first read, :class:`Deferred`)."""
    goals: tuple[GoalReport, ...] = ()
    """one report per goal of the problem (made when first read, :class:`Deferred`)."""
    trace: Trace | None = None
    solver: str = ""
    message: str = ""
    closest_reach: Array | None = None
    """for an unreachable single position goal: the nearest reachable point (m), when known."""
    solutions: tuple[Array, ...] = ()
    """every solution branch an analytic solver found (each (nq,)); ``q`` is one of them."""


class Deferred:
    """A value made when first read: ``fn(*args)``. A result field that costs more than its
    readers are worth on the hot path (the per-goal reports of every solve: a drag reads only q)
    holds one of these until it is read (:func:`_deferred_field`); equal, pickled and copied as the
    value itself."""

    __slots__ = ("args", "fn")

    def __init__(self, fn: object, *args: object) -> None:
        self.fn = fn
        self.args = args


def _deferred_field(cls: type, name: str) -> None:
    """Make dataclass field ``name`` of the frozen ``cls`` a property over ``__dict__["_" + name]``
    that turns a :class:`Deferred` into its value (once, when first read). The dataclass's
    ``__init__`` (and so ``dataclasses.replace``) stores through the setter; every reader —
    attribute access, ``==``, ``repr``, ``dataclasses.fields`` users, pickling through
    ``__getstate__`` — sees the value."""
    slot = "_" + name

    def get(self: object) -> object:
        v = self.__dict__[slot]
        if type(v) is Deferred:
            v = self.__dict__[slot] = v.fn(*v.args)  # type: ignore[operator]
        return v

    def put(self: object, value: object) -> None:  # (the frozen dataclass's __init__ stores through it)
        self.__dict__[slot] = value

    setattr(cls, name, property(get, put))


def _result_state(self: SolveResult) -> dict:
    """A result's pickled state: every deferred field made (:func:`_deferred_field`)."""
    d = dict(self.__dict__)
    for k in _DEFERRED:
        d["_" + k] = getattr(self, k)
    return d


#: the fields of :class:`SolveResult` made when first read
_DEFERRED = ("active_limits", "goals")
for _name in _DEFERRED:
    _deferred_field(SolveResult, _name)
SolveResult.__getstate__ = _result_state  # type: ignore[method-assign]
del _name


def stack_goals(problem: Problem, kin: Kinematics) -> tuple[list[Array], list[Array]]:
    """Error vectors and Jacobians of every goal: lists of (..., rows_i) and (..., rows_i, nq).

    ``J_i @ dq`` is the first-order change of the *current* value, so ``e_i − J_i dq`` is the
    error after a step dq. Works for a single kinematics state or a batch. The per-goal split
    of the one stacked evaluation, :class:`ikcore.goals.GoalStack`.
    """
    from .goals import GoalStack  # (ikcore.goals imports this module)

    return GoalStack.of(problem.model, problem.goals).split(kin, [g.target for g in problem.goals])


def goal_residuals(goal: Goal, e: Array) -> tuple[Array, Array]:
    """(position residual norm, orientation residual norm) of one goal's error (..., rows)."""
    k = goal.kind
    zero = np.zeros(e.shape[:-1])
    if k is GoalKind.ORIENTATION:
        return zero, np.linalg.norm(e, axis=-1)
    if k is GoalKind.POSE or (k is GoalKind.LOOP and goal.loop_pose):
        return np.linalg.norm(e[..., :3], axis=-1), np.linalg.norm(e[..., 3:], axis=-1)
    return np.linalg.norm(e, axis=-1), zero
