"""IK solvers: one registry the UI lists, and free entry points that dispatch through it.

>>> from ikcore import presets
>>> from ikcore.problem import Problem, position_goal
>>> from ikcore.solvers import solve, LMParams
>>> arm = presets.two_link_arm()
>>> problem = Problem(arm, (position_goal("tip", [1.2, 0.0, 0.8]),))
>>> solve(problem, arm.rest, LMParams()).status.value
'converged'

Entry points (none of them modifies its arguments):

* :func:`solve` ``(problem, q0, params=None, *, trace=False, rng=None) -> SolveResult`` — the
  method is chosen by the type of ``params`` (an instance of a registered parameters class), or
  by a registry key (``"dls"``: default parameters); None means Levenberg–Marquardt.
* :func:`start` / :func:`step` / :func:`finish` — the same solve one iteration at a time, through
  an explicit immutable :class:`SolverState`, so a viewer can animate and scrub.
* :func:`solve_batch` ``(problem, Q0 (B, nq), targets=None (B, ...), params=None, *, rng=None)
  -> BatchResult`` — B problems at once, vectorised (no Python loop over B) for the methods with
  ``supports_batch``; ``targets`` gives each element its own target for the problem's single goal.
* :class:`SolverRegistry` — solvers by key; :data:`DEFAULT` (the built-ins and users' solver
  files: the app's and the CLI's) behind :data:`SOLVERS`, :func:`get_solver`,
  :func:`register_solver`, :func:`solver_for`; every entry point takes ``registry=`` for another.

Modules: :mod:`.base` (parameters and the :class:`Settings` the loop reads, registry entries,
states), :mod:`.analytic` (2-segment arm, 3-link planar arm), :mod:`.jacobian` (transpose,
pseudo-inverse, DLS, SDLS, Levenberg–Marquardt, and the limit handling they share; LM — one
goal or several, chain or tree — runs in the compiled kernel of :mod:`ikcore.compiled`, which
holds its rule, driven by :mod:`._lmkernel`), :mod:`._soa` (the batched damped solve in
struct-of-arrays layout), :mod:`.ccd`, :mod:`.fabrik`, :mod:`.loop` (the common loop: state, rules, progress), :mod:`.verdicts` (stopping
rules, the UNREACHABLE criterion), :mod:`.drivers` (single solves, batches, restarts), :mod:`.stepping`, :mod:`.evaluate` (the one goal evaluator:
stacked goal errors / Jacobians with √w row weights, the multi-goal :class:`ikcore.goals.GoalStack`,
finite differences; a single site on a serial chain runs through :mod:`ikcore.kinematics.chain`),
:mod:`.nullspace` (strict-priority null-space steps) and :mod:`.prioritized` (the multi-goal
solver: levels from the goal stack).

Which method: Levenberg–Marquardt (``"lm"``, the default) is the robust all-rounder and the
fastest here for full-pose targets; a single solve whose first attempt fails restarts from random
configurations within ``restart_budget`` (0.1 s) by default (TRAC-IK style: full-pose targets on
the Panda URDF from home 18/30 → 30/30); ``restarts = N`` gives a fixed count (and batches restarts).
DLS / pseudo-inverse / transpose / SDLS / CCD / FABRIK are there to be compared — each behaves as
its paper describes, with the shared safeguards documented in :mod:`.jacobian`.

Measured on the 2-core reference machine (``ikplay bench solvers``; numpy only): Panda full pose
from the ready pose, LM + restarts: 100 % of 1000 targets within limits, median 0.8 ms (8
iterations at ~70 µs each — numpy call overhead bounds an iteration); tracking a drag: median
0.19 ms, no jumps; 10,000 full-pose targets batched: ~9,000 solves/s at 100 %; a 100-link chain
tracking a position: 0.37 ms.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import SolverError, unknown_name
from ..problem import GoalKind, Problem, SolveResult
from . import drivers, loop, stepping
from .analytic import ThreeLinkParams, TwoLinkParams, solve_three_link, solve_two_link
from .base import BatchResult, Settings, SolverInfo, SolverParams, SolverState, on_limits, param
from .ccd import CCDMethod, CCDParams
from .evaluate import Evaluator
from .fabrik import FABRIKMethod, FABRIKParams
from .fabrik_spatial import check_model as fabrik_check_model
from .jacobian import (
    DLSMethod,
    DLSParams,
    JacobianParams,
    JacobianTransposeParams,
    LMMethod,
    LMParams,
    PinvMethod,
    PseudoInverseParams,
    SDLSMethod,
    SDLSParams,
    TransposeMethod,
)

__all__ = [
    "DEFAULT",
    "SOLVERS",
    "BatchResult",
    "CCDParams",
    "DLSParams",
    "Evaluator",
    "FABRIKParams",
    "JacobianParams",
    "JacobianTransposeParams",
    "LMParams",
    "PseudoInverseParams",
    "SDLSParams",
    "Settings",
    "SolverInfo",
    "SolverParams",
    "SolverRegistry",
    "SolverState",
    "ThreeLinkParams",
    "TwoLinkParams",
    "finish",
    "get_solver",
    "param",
    "register_solver",
    "solve",
    "solve_batch",
    "solver_for",
    "start",
    "step",
    "unregister_solver",
]

Array = NDArray[np.float64]


class SolverRegistry:
    """A set of solvers by key (what a UI lists) and the parameters class each one takes.

    :data:`DEFAULT` is the registry the app and the CLI use (the built-ins, and users' solver
    files); a test or a user's sandbox makes its own (:meth:`with_builtins`, or empty) and passes
    it as ``registry=`` to the entry points, so what it registers leaves the default untouched.
    """

    def __init__(self) -> None:
        self.solvers: dict[str, SolverInfo] = {}
        """every registered solver by key, in the order the UI lists them."""
        self.by_params: dict[type, str] = {}
        """the key of the solver each parameters class belongs to."""

    @classmethod
    def with_builtins(cls) -> SolverRegistry:
        """A new registry holding this package's solvers."""
        reg = cls()
        for info in _builtin_infos():
            reg.register(info)
        return reg

    def register(self, info: SolverInfo, *, replace: bool = False) -> SolverInfo:
        """Add a solver (a user's own solver file calls this, through :func:`register_solver`).

        Raises :class:`SolverError` when the key or parameter type is already taken (unless
        ``replace``) or when ``params_type`` is not a :class:`SolverParams` subclass.
        """
        if not isinstance(info, SolverInfo):
            raise SolverError(f"register_solver needs a SolverInfo, got {type(info).__name__}")
        if not (isinstance(info.params_type, type) and issubclass(info.params_type, SolverParams)):
            raise SolverError(f"solver {info.key!r}: params_type must subclass SolverParams")
        if not info.key or not info.key.replace("_", "").isalnum():
            raise SolverError(f"solver key {info.key!r} must be a non-empty identifier like 'my_ik'")
        if not replace:
            if info.key in self.solvers:
                raise SolverError(f"a solver with key {info.key!r} is already registered (pass replace=True)")
            if info.params_type in self.by_params:
                raise SolverError(
                    f"{info.params_type.__name__} already belongs to solver "
                    f"{self.by_params[info.params_type]!r}; give each solver its own parameters class"
                )
        old = self.solvers.get(info.key)
        if old is not None:
            self.by_params.pop(old.params_type, None)
        self.solvers[info.key] = info
        self.by_params[info.params_type] = info.key
        return info

    def unregister(self, key: str) -> SolverInfo:
        """Remove a solver (e.g. a user's solver file being unloaded) and return its entry;
        :class:`~ikcore.errors.UnknownNameError` lists the valid keys."""
        info = self.get(key)
        del self.solvers[key]
        if self.by_params.get(info.params_type) == key:
            del self.by_params[info.params_type]
        return info

    def get(self, name: str) -> SolverInfo:
        """The entry for a key; :class:`~ikcore.errors.UnknownNameError` lists the valid ones."""
        try:
            return self.solvers[name]
        except (KeyError, TypeError):
            raise unknown_name("solver", name, self.solvers) from None

    def resolve(self, params: SolverParams | str | None) -> tuple[SolverInfo, SolverParams]:
        """``params`` (instance, key or None: Levenberg–Marquardt) → ``(info, params instance)``."""
        if params is None:
            info = self.get("lm")
            return info, info.params_type()
        if isinstance(params, str):
            info = self.get(params)
            return info, info.params_type()
        for cls in type(params).__mro__:
            key = self.by_params.get(cls)
            if key is not None:
                return self.solvers[key], params
        raise SolverError(
            f"no registered solver takes {type(params).__name__}; registered parameter types: "
            + ", ".join(t.__name__ for t in self.by_params)
        )


#: The registry the app and the CLI use.
DEFAULT = SolverRegistry()
#: :data:`DEFAULT`'s solvers by key, in the order the UI lists them.
SOLVERS: dict[str, SolverInfo] = DEFAULT.solvers
_BY_PARAMS: dict[type, str] = DEFAULT.by_params


def register_solver(info: SolverInfo, *, replace: bool = False) -> SolverInfo:
    """Add a solver to :data:`DEFAULT` (:meth:`SolverRegistry.register`)."""
    return DEFAULT.register(info, replace=replace)


def unregister_solver(key: str) -> SolverInfo:
    """Remove a solver from :data:`DEFAULT` (:meth:`SolverRegistry.unregister`)."""
    return DEFAULT.unregister(key)


def get_solver(name: str) -> SolverInfo:
    """:data:`DEFAULT`'s entry for a key (:meth:`SolverRegistry.get`)."""
    return DEFAULT.get(name)


def solver_for(
    params: SolverParams | str | None, registry: SolverRegistry | None = None
) -> tuple[SolverInfo, SolverParams]:
    """Resolve ``params`` (instance, key or None) to ``(info, params instance)`` in ``registry``
    (default :data:`DEFAULT`)."""
    return (registry or DEFAULT).resolve(params)


def _check(problem: Problem, info: SolverInfo) -> None:
    if not isinstance(problem, Problem):
        raise SolverError(f"expected a Problem, got {type(problem).__name__}")
    info.check_problem(problem)


def solve(
    problem: Problem,
    q0: ArrayLike | None = None,
    params: SolverParams | str | None = None,
    *,
    trace: bool = False,
    rng: np.random.Generator | None = None,
    registry: SolverRegistry | None = None,
) -> SolveResult:
    """Solve ``problem`` from ``q0`` (default: the model's rest pose) with the method of ``params``.

    ``trace=True`` records every iteration (error, q, step, damping, singular values) in
    ``result.trace``. ``rng`` drives random restarts (default: ``params.seed``). ``registry``
    (default :data:`DEFAULT`, as for every entry point) resolves ``params``.
    """
    info, p = solver_for(params, registry)
    _check(problem, info)
    q = problem.model.rest if q0 is None else q0
    return info.solve(problem, np.array(q, dtype=float), p, trace, rng)


def start(
    problem: Problem,
    q0: ArrayLike | None = None,
    params: SolverParams | str | None = None,
    *,
    registry: SolverRegistry | None = None,
) -> SolverState:
    """The state before the first iteration (error evaluated at ``q0``, clipped into the limits)."""
    info, p = solver_for(params, registry)
    _check(problem, info)
    if info.start is None:
        raise SolverError(f"solver {info.key!r} has no single-step mode")
    q = problem.model.rest if q0 is None else q0
    return info.start(problem, np.array(q, dtype=float), p)


def step(
    problem: Problem,
    state: SolverState,
    params: SolverParams | str | None = None,
    *,
    registry: SolverRegistry | None = None,
) -> SolverState:
    """One iteration: a new state (``state`` is unchanged; a finished state is returned as is).

    Repeating ``step`` from :func:`start` until ``state.done`` reaches the same configuration as
    :func:`solve` (without restarts).
    """
    info, p = solver_for(params, registry)
    if info.step is None:
        raise SolverError(f"solver {info.key!r} has no single-step mode")
    if state.solver and state.solver != info.key:
        raise SolverError(f"state comes from solver {state.solver!r}, not {info.key!r}; call start() again")
    return info.step(problem, state, p)


def finish(
    problem: Problem,
    state: SolverState,
    params: SolverParams | str | None = None,
    *,
    registry: SolverRegistry | None = None,
) -> SolveResult:
    """The :class:`SolveResult` of a stepped solve (at any point)."""
    info, p = solver_for(params, registry)
    if info.finish is None:
        raise SolverError(f"solver {info.key!r} has no single-step mode")
    return info.finish(problem, state, p)


def solve_batch(
    problem: Problem,
    Q0: ArrayLike,
    targets: ArrayLike | None = None,
    params: SolverParams | str | None = None,
    *,
    rng: np.random.Generator | None = None,
    registry: SolverRegistry | None = None,
) -> BatchResult:
    """Solve B independent problems of one model at once.

    ``Q0`` (B, nq) start configurations; ``targets`` (optional) each element's target for the
    problem's single goal: (B, 3) position, (B, 3, 3) orientation, (B, 4, 4) pose. Methods with
    ``supports_batch`` are vectorised over B (every iterative method: the Jacobian ones, CCD and
    FABRIK; and the analytic 2-link arm); for the others (the analytic 3-link arm, the multi-goal
    prioritized solver, a user's solver) this falls back to one solve per element.
    """
    info, p = solver_for(params, registry)
    _check(problem, info)
    Q = np.array(Q0, dtype=float)
    if info.batch is not None:
        return info.batch(problem, Q, None if targets is None else np.array(targets, dtype=float), p, rng)
    return _loop_batch(problem, info, Q, targets, p, rng)


def _loop_batch(
    problem: Problem,
    info: SolverInfo,
    Q0: Array,
    targets: ArrayLike | None,
    params: SolverParams,
    rng: np.random.Generator | None,
) -> BatchResult:
    """Fallback for methods without a vectorised path: one solve per element."""
    import time

    from ..problem import Status

    t0 = time.perf_counter()
    Q0 = problem.model.check_q(Q0, "Q0")
    B = Q0.shape[0]
    T = None
    if targets is not None:
        T = Evaluator(problem, np.asarray(targets, dtype=float)).targets
        assert T is not None
        if T.shape[0] != B:
            from ..errors import ShapeError

            raise ShapeError(f"targets has {T.shape[0]} entries but Q0 has {B}")
    qs, st, pe, oe, its = [], [], [], [], []
    for i in range(B):
        pr = problem if T is None else problem.with_goals((problem.goals[0].with_target(T[i]),))
        r = info.solve(pr, Q0[i], params, False, rng)
        qs.append(r.q)
        st.append(r.status)
        pe.append(r.position_error)
        oe.append(r.orientation_error)
        its.append(r.iterations)
    q = np.array(qs).reshape(B, problem.model.nq)
    status = np.empty(B, dtype=object)
    status[:] = st if st else []
    del Status
    return BatchResult(
        q=q,
        status=status,
        position_error=np.array(pe, dtype=float),
        orientation_error=np.array(oe, dtype=float),
        iterations=np.array(its, dtype=np.int64),
        within_limits=problem.model.within_limits(q),
        wall_time=time.perf_counter() - t0,
        solver=info.key,
        active_limits=on_limits(problem, q),
    )


# -- the built-in solvers -------------------------------------------------------------------------------


def _iterative_entry(
    method: loop.Method,
    key: str,
    name: str,
    description: str,
    params_type: type[SolverParams],
    *,
    supports_batch: bool = True,
    supports_multi_goal: bool = True,
    needs_chain: bool = False,
    goal_kinds: tuple[GoalKind, ...] = tuple(GoalKind),
    family: str = "jacobian",
    check_model: Any = None,
) -> SolverInfo:
    def _solve(problem: Problem, q0: Array, p: SolverParams, trace: bool, rng: Any) -> SolveResult:
        return drivers.run_single(problem, method, q0, p, trace=trace, rng=rng)

    def _start(problem: Problem, q0: Array, p: SolverParams) -> SolverState:
        return stepping.start_state(problem, method, q0, p)

    def _step(problem: Problem, state: SolverState, p: SolverParams) -> SolverState:
        return stepping.step_state(problem, method, state, p)

    def _finish(problem: Problem, state: SolverState, p: SolverParams) -> SolveResult:
        return stepping.finish_state(problem, method, state, p)

    def _batch(problem: Problem, Q0: Array, targets: Array | None, p: SolverParams, rng: Any) -> BatchResult:
        return drivers.batch_solve(problem, method, Q0, targets, p, rng)

    return SolverInfo(
        key=key,
        name=name,
        description=description,
        params_type=params_type,
        solve=_solve,
        start=_start,
        step=_step,
        finish=_finish,
        batch=_batch if supports_batch else None,
        supports_batch=supports_batch,
        supports_multi_goal=supports_multi_goal,
        needs_chain=needs_chain,
        goal_kinds=goal_kinds,
        family=family,
        check_model=check_model,
    )


def _builtin_infos() -> list[SolverInfo]:
    """This package's solvers, in the order the UI lists them."""
    from .prioritized import solver_infos  # the multi-goal solvers (issue 4)

    return [
        solve_two_link.info,  # type: ignore[attr-defined]
        solve_three_link.info,  # type: ignore[attr-defined]
        _iterative_entry(
            TransposeMethod(),
            "transpose",
            "Jacobian transpose",
            "dq = α Jᵀe with Buss's optimal α: cheap, robust, slow near the goal",
            JacobianTransposeParams,
        ),
        _iterative_entry(
            PinvMethod(),
            "pinv",
            "SVD pseudo-inverse",
            "dq = J⁺e via the SVD, small singular values cut off: fast, jumpy near singularities",
            PseudoInverseParams,
        ),
        _iterative_entry(
            DLSMethod(),
            "dls",
            "Damped least squares",
            "dq = Jᵀ(JJᵀ + λ²I)⁻¹e, λ fixed or adaptive near singularities; clamped targets",
            DLSParams,
        ),
        _iterative_entry(
            SDLSMethod(),
            "sdls",
            "Selectively damped LS",
            "Buss & Kim 2005: each singular direction damped by how far it moves the joints",
            SDLSParams,
        ),
        _iterative_entry(
            LMMethod(),
            "lm",
            "Levenberg–Marquardt",
            "Gauss–Newton with error-dependent damping (Sugihara / Chan) and step rejection",
            LMParams,
        ),
        _iterative_entry(
            CCDMethod(),
            "ccd",
            "Cyclic coordinate descent",
            "one joint at a time, each to its exact optimum (pin, prism, ball)",
            CCDParams,
            supports_batch=True,
            goal_kinds=(GoalKind.POSITION, GoalKind.ORIENTATION, GoalKind.POSE),
            family="heuristic",
        ),
        _iterative_entry(
            FABRIKMethod(),
            "fabrik",
            "FABRIK",
            "forward and backward reaching on joint positions (chains of pins and ball joints)",
            FABRIKParams,
            supports_batch=True,
            supports_multi_goal=False,
            needs_chain=True,
            goal_kinds=(GoalKind.POSITION,),
            family="heuristic",
            check_model=fabrik_check_model,
        ),
        *solver_infos(),
    ]


for _info in _builtin_infos():
    DEFAULT.register(_info)
del _info
