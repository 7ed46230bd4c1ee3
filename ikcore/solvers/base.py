"""The shared vocabulary of the solvers: parameters, registry entries, the stepping state, batches.

* :class:`SolverParams` — base of every method's frozen parameter dataclass. Each field carries
  ``metadata`` the viewer turns into a widget: ``min``, ``max``, ``log`` (logarithmic slider),
  ``help`` (one line, with units), ``choices`` (for strings) and ``integer``. Construction
  validates every field against it and raises :class:`~ikcore.errors.InputError` naming the field.
* :class:`SolverInfo` — one registry entry (what the UI lists): key, display name, description,
  parameter type, flags, and the functions that implement it.
* :class:`SolverState` — the explicit state of an iterative solve between two iterations, so a
  viewer can step one iteration at a time and keep earlier states to scrub back.
* :class:`BatchResult` — the outcome of B independent solves done at once.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..problem import Goal, GoalKind, Key, Problem, SolveResult, Status

if TYPE_CHECKING:
    from .loop import Paused

__all__ = [
    "BatchResult",
    "Settings",
    "SolverInfo",
    "SolverParams",
    "SolverState",
    "param",
]

Array = NDArray[np.float64]


def param(
    default: Any,
    *,
    min: float | None = None,
    max: float | None = None,
    log: bool = False,
    help: str = "",
    choices: tuple[str, ...] | None = None,
    integer: bool = False,
) -> Any:
    """A dataclass field with the slider metadata the viewer reads (see the module docstring)."""
    md: dict[str, Any] = {"help": help, "log": log, "integer": integer}
    if min is not None:
        md["min"] = min
    if max is not None:
        md["max"] = max
    if choices is not None:
        md["choices"] = tuple(choices)
    return field(default=default, metadata=md)


@dataclass(frozen=True)
class Settings:
    """The settings the common iteration framework (:mod:`ikcore.solvers.loop`) reads from
    every method's parameters, typed, with the value a method gets when its parameters class
    does not expose the setting as a field (a slider): :attr:`SolverParams.settings`.
    """

    stall_tol: float = 1e-7
    """relative decrease of E per iteration that counts as progress."""
    stall_patience: int = 10
    """iterations without progress before the solve stops (and gets a verdict)."""
    grad_tol: float = 1e-2
    """relative projected gradient below which a stall is a stationary point (the proof test)."""
    backtrack: bool = False
    """halve a step that increases E (the Jacobian methods' monotone steps)."""
    restarts: int = 0
    """random restarts after a failed attempt."""
    auto_restarts: bool = False
    """with ``restarts = 0``: a failed single solve restarts until ``restart_budget`` is spent."""
    restart_budget: float = 0.0
    """wall-time budget of those automatic restarts (s)."""
    attempt_iterations: int = 0
    """iteration cap of each restart (0: the problem's ``max_iterations``)."""
    seed: int = 0
    """seed of the restart generator."""
    time_budget: float = 0.0
    """the method's own wall-time budget per solve (s); 0 = none (the problem's applies)."""
    jacobian: str = "analytic"
    """``"analytic"`` or ``"finite_difference"`` Jacobians."""
    fd_eps: float = 1e-6
    """finite-difference step (rad / m)."""

    def __post_init__(self) -> None:
        # a method's field may hold 3.0 for an integer setting (validated whole, not int)
        d = self.__dict__
        for name, conv in _SETTING_CONVERSIONS:
            d[name] = conv(d[name])


_SETTING_TYPES: dict[str, Callable[[Any], Any]] = {"int": int, "float": float, "bool": bool}
_SETTING_NAMES = tuple(f.name for f in dataclasses.fields(Settings))
#: (field, conversion) of every typed setting (what ``Settings.__post_init__`` applies)
_SETTING_CONVERSIONS = tuple(
    (f.name, _SETTING_TYPES[str(f.type)])
    for f in dataclasses.fields(Settings)
    if str(f.type) in _SETTING_TYPES
)


@dataclass(frozen=True)
class SolverParams:
    """Base class of every method's parameters (frozen; validated against field metadata)."""

    @functools.cached_property
    def settings(self) -> Settings:
        """The framework's settings (:class:`Settings`) from this method's fields of those
        names; the others keep the defaults. Computed once per parameters object."""
        d = self.__dict__
        key = d.get("identity")
        hit = _SETTINGS.get(key) if key is not None else None
        if hit is None:
            hit = Settings(**{k: d[k] for k in _SETTING_NAMES if k in d and d[k] is not None})
            if key is not None:
                if len(_SETTINGS) > 1024:
                    _SETTINGS.clear()
                _SETTINGS[key] = hit
        return hit

    def __post_init__(self) -> None:
        d = self.__dict__
        fields = _fields(type(self))
        values = tuple(d[f.name] for f in fields)
        # the value types are part of the key: 1 == True == 1.0, yet only True is a valid bool
        key: tuple[Any, ...] | None = (type(self), values, tuple(map(type, values)))
        try:
            key = Key(key)  # (hashed once: every solve's context is looked up by it)
        except TypeError:  # an unhashable value: validated every time
            key = None
        seen = _VALID.get(key) if key is not None else None
        if seen is not None:  # these very values passed before (the viewer rebuilds them per solve)
            d["identity"] = seen  # (the first one's key: equal parameters share one object)
            return
        self._validate(fields)
        if key is not None:
            if len(_VALID) > 4096:
                _VALID.clear()
            _VALID[key] = key
            d["identity"] = key

    def _validate(self, fields: tuple[dataclasses.Field, ...]) -> None:
        """Every field against its metadata (:func:`param`): choices, booleans, numbers (whole
        where ``integer``, finite, within ``min`` / ``max``); raises :class:`InputError`."""
        d = self.__dict__
        for f in fields:
            v = d[f.name]
            md = f.metadata
            if "choices" in md:
                if v not in md["choices"]:
                    raise InputError(
                        f"{self._where(f)}={v!r} invalid; valid: {', '.join(map(repr, md['choices']))}"
                    )
                continue
            default = f.default
            if isinstance(default, bool) and not isinstance(v, bool):
                raise InputError(f"{self._where(f)}={v!r} must be true or false")
            if isinstance(v, bool) or v is None:
                continue
            numeric = isinstance(default, (int, float))  # (a bool default was handled above)
            if numeric and not isinstance(v, (int, float)):
                raise InputError(f"{self._where(f)}={v!r} must be a number")
            if isinstance(v, (int, float)):
                if md.get("integer") and int(v) != v:
                    raise InputError(f"{self._where(f)}={v!r} must be a whole number")
                try:
                    finite = math.isfinite(float(v))
                except OverflowError:  # an int too large for a float
                    finite = False
                if not finite:
                    raise InputError(f"{self._where(f)}={v!r} must be a finite number")
                lo, hi = md.get("min"), md.get("max")
                if (lo is not None and v < lo) or (hi is not None and v > hi):
                    raise InputError(f"{self._where(f)}={v!r} out of range; valid: [{lo}, {hi}]")

    def _where(self, f: dataclasses.Field) -> str:
        """``Class.field``: where an invalid value is (built only for the message)."""
        return f"{type(self).__name__}.{f.name}"

    @functools.cached_property
    def identity(self) -> tuple[Any, ...]:
        """``(type, field values, their types)``: equal parameters give equal keys, so caches
        made per parameters (a solve's context per structure, its settings) serve new but equal
        parameter objects — the viewer builds its parameters afresh for every solve. Set when
        the object is validated; unhashable field values key by object identity instead."""
        return (type(self), id(self))  # (valid values that are hashable set it at construction)

    def replace(self, **changes: Any) -> SolverParams:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def fields_metadata(cls) -> dict[str, Mapping[str, Any]]:
        """``{field name: metadata}`` in declaration order (what the viewer builds sliders from)."""
        return {f.name: f.metadata for f in dataclasses.fields(cls)}


def _fields(cls: type) -> tuple[dataclasses.Field, ...]:
    """``dataclasses.fields(cls)``, kept per class (it is asked for every parameters object)."""
    out = _FIELDS.get(cls)
    if out is None:
        out = _FIELDS[cls] = dataclasses.fields(cls)
    return out


_FIELDS: dict[type, tuple[dataclasses.Field, ...]] = {}
#: (type, field values) of parameters that passed validation, and their settings (frozen, shared)
_VALID: dict[Key, Key] = {}
_SETTINGS: dict[tuple[Any, ...], Settings] = {}


@dataclass(frozen=True, eq=False)
class SolverState:
    """The state of an iterative solve between iterations. Immutable: :func:`step` returns a new one.

    ``status`` is None while the solver would continue, else the verdict it reached (the viewer
    stops animating then). An iterative method (:mod:`ikcore.solvers.loop`) keeps its whole
    iteration state in ``paused`` (the Levenberg–Marquardt multiplier μ, the stall counter, ...),
    so stepping is a pure function of the state; other solvers keep what they need in ``memory``.
    """

    q: Array
    """(nq,) the current configuration (read-only)."""
    iteration: int
    damping: float
    """damping λ used by the last iteration (step size α for the transpose method; NaN if none)."""
    error: float
    """sum of per-goal residual norms (m + rad) at ``q``."""
    step_norm: float
    """norm of the joint change of the last iteration (rad / m)."""
    solver: str
    status: Status | None = None
    memory: Mapping[str, Any] = field(default_factory=dict)
    e: Array | None = field(default=None, repr=False)
    """(m,) cached stacked error at q (unweighted)."""
    J: Array | None = field(default=None, repr=False)
    """(m, nq) cached stacked Jacobian at q."""
    paused: Paused | None = field(default=None, repr=False)
    """an iterative method's state between steps (:class:`ikcore.solvers.loop.Paused`)."""

    @property
    def done(self) -> bool:
        """True once the solver has reached a verdict."""
        return self.status is not None


@dataclass(frozen=True, eq=False)
class BatchResult:
    """B independent solves of one model (same goal kind), done at once. Arrays have leading B."""

    q: Array
    """(B, nq) final configurations."""
    status: NDArray[np.object_]
    """(B,) :class:`~ikcore.problem.Status` of each solve."""
    position_error: Array
    """(B,) largest position residual over goals (m)."""
    orientation_error: Array
    """(B,) largest orientation residual over goals (rad)."""
    iterations: NDArray[np.int64]
    """(B,) iterations used (summed over restarts)."""
    within_limits: NDArray[np.bool_]
    """(B,) True where q respects the model's joint limits."""
    wall_time: float
    """seconds for the whole batch."""
    solver: str = ""
    restarts: NDArray[np.int64] | None = None
    """(B,) random restarts used per element (None when restarts were off)."""
    active_limits: NDArray[np.bool_] | None = None
    """(B, nq) True where q sits on a limit (as :attr:`SolveResult.active_limits`; all False when
    the problem does not use limits)."""

    @property
    def converged(self) -> NDArray[np.bool_]:
        """(B,) True where every goal was met."""
        return np.array([s is Status.CONVERGED for s in self.status], dtype=bool)

    @property
    def success_rate(self) -> float:
        """Fraction of solves that converged (0..1)."""
        return float(self.converged.mean()) if len(self.status) else 0.0

    def __len__(self) -> int:
        return int(self.q.shape[0])


SolveFn = Callable[..., SolveResult]


@dataclass(frozen=True)
class SolverInfo:
    """A registry entry: what the UI lists and the functions behind it.

    ``solve(problem, q0, params, trace, rng) -> SolveResult`` is required; ``start(problem, q0,
    params) -> SolverState``, ``step(problem, state, params) -> SolverState`` and ``finish(problem,
    state, params) -> SolveResult`` give single-iteration stepping; ``batch(problem, Q0, targets,
    params, rng) -> BatchResult`` is the vectorised path (when ``supports_batch``).
    """

    key: str
    name: str
    description: str
    params_type: type[SolverParams]
    solve: SolveFn
    start: Callable[..., SolverState] | None = None
    step: Callable[..., SolverState] | None = None
    finish: Callable[..., SolveResult] | None = None
    batch: Callable[..., BatchResult] | None = None
    supports_batch: bool = False
    supports_multi_goal: bool = False
    analytic: bool = False
    needs_chain: bool = False
    """True when the method only works on a particular model shape (planar chain, 2-link arm)."""
    goal_kinds: tuple[GoalKind, ...] = tuple(GoalKind)
    """goal kinds the method accepts."""
    family: str = "jacobian"
    """grouping for the UI: "analytic", "jacobian", "heuristic", "prioritized", "user"."""
    check_model: Callable[[Problem], None] | None = None
    """raises :class:`~ikcore.errors.SolverError` when the method cannot take the problem's model
    (e.g. FABRIK and a prismatic joint); part of :meth:`check_problem`."""
    supports_hard_goals: bool = False
    """True when the method keeps hard goals (foot plants, loop closures) within tolerance at every
    answer while it pursues other goals (the prioritized / weighted solver: hard goals are its top
    level and are restored before it returns). Methods without it refuse a problem with a hard
    goal among several (:meth:`refused_hard_goal`): blending a constraint with the other goals by
    weight lets it slide."""

    def refused_hard_goal(self, goals: tuple[Goal, ...] | list[Goal]) -> Goal | None:
        """The hard goal this method refuses among ``goals`` (None when it takes them all): any
        hard goal when there are several goals and the method lacks ``supports_hard_goals``."""
        if self.supports_hard_goals or len(goals) < 2:
            return None
        return next((g for g in goals if g.hard), None)

    def check_problem(self, problem: Problem) -> None:
        """Raise :class:`~ikcore.errors.SolverError` when the method cannot take this problem."""
        goals = problem.goals
        if self.check_model is not None:
            self.check_model(problem)
        if len(goals) == 1 and goals[0].kind in self.goal_kinds:  # the drag's case, checked per frame
            return
        from ..errors import SolverError

        bad = [g for g in goals if g.kind not in self.goal_kinds]
        if bad:
            kinds = ", ".join(k.value for k in self.goal_kinds)
            raise SolverError(
                f"solver {self.key!r} does not handle {bad[0].kind.value} goals ({bad[0].label}); "
                f"it handles: {kinds}"
            )
        if len(problem.goals) > 1 and not self.supports_multi_goal:
            raise SolverError(
                f"solver {self.key!r} takes one goal, the problem has {len(problem.goals)}; "
                "use a Jacobian method (e.g. 'lm' or 'dls') for several goals"
            )
        hard = self.refused_hard_goal(goals)
        if hard is not None:
            raise SolverError(
                f"solver {self.key!r} cannot hold hard goal {hard.label!r} while it pursues the other "
                f"{len(goals) - 1} goal(s) (it blends them by weight, so a constraint would slide); "
                "use the 'prioritized' (or 'weighted') solver, which keeps hard goals exact"
            )


def on_limits(problem: Problem, q: Array) -> NDArray[np.bool_]:
    """(…, nq) True where q lies within 1e-9 of a limit (or beyond it); all False when the problem
    does not use limits. What :attr:`SolveResult.active_limits` reports."""
    q = np.asarray(q, dtype=float)
    if not problem.use_limits:
        return np.zeros(q.shape, dtype=bool)
    return (q <= problem.lower + 1e-9) | (q >= problem.upper - 1e-9)
