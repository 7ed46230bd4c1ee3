"""The timeline: a target trajectory over time, solved per frame, played and scrubbed.

The lecture's ``scene-over-time`` (an animation is a scene(t); IK poses the figure frame by frame),
``smoothness`` (control points as DOF) and ``constrained-interpolation`` slides. A trajectory is
``n`` target positions ``p_0 … p_{n−1}`` for one goal at equal time steps ``h = duration / (n − 1)``
(frame k at ``t_k = k·h``); the scene's other goals stay as they are (planted feet stay planted).
Two fits, both from :mod:`ikcore.trajectory` (one implementation):

* ``"track"``: :func:`ikcore.trajectory.track` solves frame after frame, each *warm-started*
  from the previous frame's answer (the first from the current pose), each within the scene's
  per-solve time budget (:func:`app.solving.time_budget`), optionally with a bound on the joint
  change per frame. The pose shown at time t is frame ``round(t / h)``'s answer.
* ``"spline"``: :func:`ikcore.trajectory.fit_spline` fits the K control points of a cubic joint
  B-spline ``q(s) = Σ B_k(s) c_k`` so that ``q(t_k / duration)`` meets frame k's target; the pose
  shown at time t is the curve at ``s = t / duration`` (smooth between the samples) and the
  target is the path interpolated linearly.

Playback (:func:`advance`) moves t by the frame's ``dt`` (never a clock), so a replay or a test
sees exactly the same frames. While a timeline is open the pose and the moving goal's target are
the current frame's; the solver panel shows the goals checked at that pose (not a fresh solve).
:func:`clear` restores the pose and target from before the timeline.

The figures shown: the per-frame error (m) at every sample, how many frames meet the goals, the
largest joint change between consecutive frames (``max_j |q_{k+1,j} − q_{k,j}|``, rad or m —
for the spline, over its dense curve too) and the wall time of the fit against its budget.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from app import solving
from app.state import AppState
from ikcore import InputError, forward_kinematics, site_jacobian, site_positions
from ikcore.problem import Goal, GoalKind, Problem, Status, goal_residuals, stack_goals
from ikcore.trajectory import SplineParams, TrackParams, bspline_basis, fit_spline, track

Array = NDArray[np.float64]

FITS = ("track", "spline")
"""the fits a timeline offers (see the module docstring)."""
MAX_FRAMES = 2000
"""most samples a timeline may have (a track solves each one)."""
SPLINE_CONTROL = 8
"""control points of the spline fit (the lecture's "DOF determined by control points")."""
SPLINE_SAMPLES = 25
"""most frames the spline fit is given (evenly spread, the first and last included)."""
SPLINE_BUDGET_S = 2.0
"""seconds the spline fit may take in all (``problem.time_budget`` of :func:`ikcore.trajectory.fit_spline`)."""
TRACK_BUDGET_S = 10.0
"""seconds a track may take in all: each frame's solve gets the interactive budget or this
divided by the number of frames, whichever is smaller."""
RECORD_MIN_FRAMES = 2


def goal_at(goal: Goal, p: Array) -> Goal:
    """``goal`` with its target position moved to ``p`` (3,) (a pose goal keeps its rotation)."""
    if goal.kind is GoalKind.POSE:
        T = np.array(goal.target, dtype=float)
        T[:3, 3] = p
        return goal.with_target(T)
    return goal.with_target(p)


@dataclass
class Timeline:
    """A target trajectory and its solved poses (``state.timeline``). Shapes: n samples, nq DOF."""

    path: Array
    """(n, 3) the goal's target at each sample (m)."""
    duration: float
    """seconds from the first sample to the last."""
    goal: int
    """index of the goal whose target moves."""
    fit: str
    """"track" or "spline"."""
    poses: Array
    """(n, nq) the pose at each sample (track: each frame's answer; spline: the curve there)."""
    errors: Array
    """(n,) the moving goal's position error at each sample (m)."""
    met: NDArray[np.bool_]
    """(n,) every goal of the scene met at that sample."""
    wall_time: float
    """seconds the fit took (shown; never asserted on)."""
    budget: float
    """seconds allowed: per frame for "track" (each solve's budget), in all for "spline"."""
    message: str = ""
    """the fit's verdict in words."""
    control: Array | None = None
    """(K, nq) the spline's control points ("spline" only)."""
    dense: Array | None = None
    """(m, nq) the spline sampled densely ("spline" only)."""
    model: object = None
    """the model the poses belong to (a model edit closes the timeline)."""
    q_before: Array = field(default_factory=lambda: np.zeros(0))
    target_before: object = None
    """the pose and the moving goal before the timeline opened (restored by :func:`clear`)."""
    t: float = 0.0
    """the time shown (s)."""
    playing: bool = False
    loop: bool = True
    """playback starts again at 0 after the end (else it stops there)."""

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.path.shape[0])

    @property
    def h(self) -> float:
        """Seconds between samples."""
        return self.duration / max(self.n - 1, 1)

    @property
    def times(self) -> Array:
        """(n,) the sample times (s)."""
        return np.linspace(0.0, self.duration, self.n)

    @property
    def frame(self) -> int:
        """The sample nearest to :attr:`t`."""
        return int(np.clip(round(self.t / self.h), 0, self.n - 1)) if self.n > 1 else 0

    @property
    def steps(self) -> Array:
        """(n−1,) the largest joint change between consecutive samples (rad or m)."""
        if self.n < 2:
            return np.zeros(0)
        return np.max(np.abs(np.diff(self.poses, axis=0)), axis=1)

    @property
    def max_step(self) -> float:
        """The largest joint change between consecutive frames (rad or m): over the samples for
        "track", over the spline's dense curve (and its samples) for "spline"."""
        s = float(self.steps.max()) if self.n > 1 else 0.0
        if self.dense is not None and len(self.dense) > 1:
            s = max(s, float(np.max(np.abs(np.diff(self.dense, axis=0)))))
        return s

    def pose_at(self, t: float) -> tuple[Array, Array]:
        """(q (nq,), target (3,)) shown at time t (module docstring)."""
        t = float(np.clip(t, 0.0, self.duration))
        if self.fit == "spline" and self.control is not None:
            s = t / self.duration if self.duration > 0 else 0.0
            q = (bspline_basis(self.control.shape[0], [s]) @ self.control)[0]
            x = t / self.h if self.n > 1 else 0.0
            k = int(min(math.floor(x), self.n - 2)) if self.n > 1 else 0
            a = x - k
            target = self.path[k] if self.n == 1 else (1 - a) * self.path[k] + a * self.path[k + 1]
            return q, np.asarray(target, dtype=float)
        k = int(np.clip(round(t / self.h), 0, self.n - 1)) if self.n > 1 else 0
        return self.poses[k].copy(), self.path[k].copy()


def check_path(state: AppState, path: object, duration: object, goal: object, fit: object) -> tuple:
    """Validate a SetTimeline's fields: (path (n, 3), duration, goal, fit) or InputError naming
    the field and the fix."""
    try:
        P = np.asarray(path, dtype=float)
    except (TypeError, ValueError):
        raise InputError("timeline path must be a list of [x, y, z] target positions (m)") from None
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 2:
        raise InputError(
            f"timeline path must be at least 2 points [x, y, z] (m) at equal time steps, got shape {P.shape}"
        )
    if P.shape[0] > MAX_FRAMES:
        raise InputError(f"timeline path has {P.shape[0]} points; at most {MAX_FRAMES} (resample it)")
    if not np.all(np.isfinite(P)):
        raise InputError("timeline path has NaN or inf coordinates")
    try:
        d = float(duration)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"timeline duration must be seconds > 0, got {duration!r}") from None
    if not (math.isfinite(d) and d > 0):
        raise InputError(f"timeline duration must be seconds > 0, got {duration!r}")
    if fit not in FITS:
        raise InputError(f"timeline fit {fit!r} unknown; valid: {', '.join(FITS)}")
    drag = state.draggable_goals()
    if not isinstance(goal, int) or goal not in drag or state.goals[goal].kind is GoalKind.COM:
        ok = [i for i in drag if state.goals[i].kind is not GoalKind.COM]
        raise InputError(
            f"timeline goal {goal!r} is not a position or pose goal of this scene; valid: "
            + (", ".join(f"{i} ({state.goals[i].label})" for i in ok) or "none")
        )
    return P, d, goal, fit


def _frame_figures(state: AppState, problem: Problem, frames: list, gi: int, Q: Array, P: Array) -> tuple:
    """(errors (n,), met (n,)): the moving goal's position error at each frame's pose, and
    whether every goal of that frame is within the problem's tolerances there (checked by FK,
    not taken from the fit's own report)."""
    model = state.model
    kin = forward_kinematics(model, Q)
    site = model.site_index(state.goals[gi].site or 0)
    err = np.linalg.norm(site_positions(model, kin, [site])[:, 0] - P, axis=1)
    met = np.ones(len(P), dtype=bool)
    for k, goals in enumerate(frames):
        errs, _ = stack_goals(problem.with_goals(goals), forward_kinematics(model, Q[k]))
        for g, e in zip(goals, errs, strict=True):
            pos, rot = (float(v) for v in goal_residuals(g, e))
            met[k] &= pos <= problem.tol_position and rot <= problem.tol_orientation
    return err, met


def build(
    state: AppState,
    path: object,
    duration: object,
    goal: object = 0,
    fit: object = "track",
    max_joint_step: float | None = None,
) -> Timeline:
    """Solve the trajectory (module docstring) from the state's pose. Raises InputError / ikcore
    errors for bad input; never changes ``state``."""
    P, d, gi, ft = check_path(state, path, duration, goal, fit)
    problem = solving.make_problem(state)
    n = len(P)
    if ft == "track":
        budget = min(float(problem.time_budget or TRACK_BUDGET_S), TRACK_BUDGET_S / n)
    else:
        budget = SPLINE_BUDGET_S
    problem = dataclasses.replace(problem, time_budget=budget)
    frames = [tuple(goal_at(g, P[k]) if i == gi else g for i, g in enumerate(state.goals)) for k in range(n)]
    q0 = state.q.copy()
    t0 = time.perf_counter()
    control = dense = None
    if ft == "track":
        res = track(problem, frames, q0, TrackParams(max_joint_step=max_joint_step))
        poses = res.trajectory.q[1:]  # row 0 is the start pose
        timed_out = sum(r.status is Status.TIME_BUDGET for r in res.results)
        how = "warm-started, frame by frame"
        if timed_out:
            how += f"; {timed_out} frames ran out of their {budget:.3g} s budget"
    else:
        # the fit sees at most SPLINE_SAMPLES of the frames (its step costs grow with the rows);
        # the figures below are checked at every frame
        keys = np.unique(np.linspace(0, n - 1, min(n, SPLINE_SAMPLES)).round().astype(int))
        s = keys / (n - 1)
        sp = SplineParams(n_control=SPLINE_CONTROL, fix_start=False)
        sr = fit_spline(problem, [frames[k] for k in keys], q0, sp, times=s)
        control, dense = sr.control, sr.trajectory.q
        poses = bspline_basis(SPLINE_CONTROL, np.linspace(0.0, 1.0, n)) @ control
        how = f"{SPLINE_CONTROL} control points fitted to {len(keys)} frames, {sr.iterations} iterations"
        if sr.status is Status.TIME_BUDGET:
            how += f"; stopped at its {budget:g} s budget"
    wall = time.perf_counter() - t0
    errors, met = _frame_figures(state, problem, frames, gi, poses, P)
    msg = f"{int(met.sum())}/{n} frames meet the goals ({how})"
    tl = Timeline(P, d, gi, ft, poses, errors, met, wall, budget, msg, control=control, dense=dense)
    tl.q_before = q0
    tl.target_before = state.goals[gi]
    tl.model = state.model
    return tl


def current(state: AppState) -> Timeline | None:
    """The open timeline, or None — a timeline whose model was edited since (its poses no
    longer fit) is closed here."""
    tl = state.timeline
    if not isinstance(tl, Timeline):
        return None
    if tl.model is not state.model or tl.goal >= len(state.goals):
        state.timeline = None
        state.message = "the timeline was closed: the model or its goals changed"
        return None
    return tl


def show(state: AppState) -> None:
    """Put the timeline's current frame into the state: the pose, the moving goal's target, and
    the goals checked at that pose (what the solver panel shows)."""
    tl = current(state)
    if tl is None:
        return
    q, target = tl.pose_at(tl.t)
    state.q = state.model.clip_to_limits(q)
    goals = list(state.goals)
    goals[tl.goal] = goal_at(goals[tl.goal], target)
    state.goals = tuple(goals)
    state.result = None
    state.pose_check = solving.check_pose(state, f"the timeline at t = {tl.t:.2f} s (frame {tl.frame + 1})")


def set_timeline(state: AppState, tl: Timeline) -> None:
    """Open ``tl`` at t = 0 (its first frame shown), replacing any open timeline (which is
    cleared first, so the pose before it is the one kept)."""
    if isinstance(state.timeline, Timeline):
        tl.q_before = state.timeline.q_before
        tl.target_before = state.timeline.target_before
    state.timeline = tl
    state.ui.show_timeline = True
    show(state)
    state.message = f"timeline: {tl.message}"


def clear(state: AppState) -> None:
    """Close the timeline: the pose and the moving goal's target from before it come back."""
    tl = state.timeline
    state.timeline = None
    if isinstance(tl, Timeline) and tl.q_before.shape == state.q.shape:
        state.q = tl.q_before.copy()
        if isinstance(tl.target_before, Goal) and tl.goal < len(state.goals):
            goals = list(state.goals)
            goals[tl.goal] = tl.target_before
            state.goals = tuple(goals)
        state.pose_check = None


def seek(state: AppState, t: float) -> None:
    """Scrub to time ``t`` (s, clamped to the trajectory); playback pauses."""
    tl = current(state)
    if tl is None:
        state.message = "no timeline to seek in"
        return
    if not math.isfinite(float(t)):
        raise InputError(f"timeline seek time must be a finite number of seconds, got {t!r}")
    tl.t = float(np.clip(float(t), 0.0, tl.duration))
    tl.playing = False
    show(state)


def play(state: AppState, on: bool, loop: bool | None = None) -> None:
    """Start / pause playback (at the end, play starts again from 0); ``loop`` (None: unchanged)
    makes playback wrap around at the end or stop there."""
    tl = current(state)
    if tl is None:
        state.message = "no timeline to play"
        return
    if loop is not None:
        tl.loop = bool(loop)
    tl.playing = bool(on)
    if tl.playing and tl.t >= tl.duration:
        tl.t = 0.0
        show(state)


def playing(state: AppState) -> bool:
    """True while a timeline plays (the playground then refreshes the solution ghosts less often,
    as during a drag)."""
    tl = state.timeline
    return isinstance(tl, Timeline) and tl.playing


def advance(state: AppState, dt: float) -> None:
    """Per frame: move a playing timeline on by the frame's ``dt`` seconds and show that frame."""
    tl = current(state)
    if tl is None or not tl.playing or not (dt > 0):
        return
    t = tl.t + float(dt)
    if t > tl.duration:
        if tl.loop:
            t = math.fmod(t, tl.duration)
        else:
            t, tl.playing = tl.duration, False
    tl.t = t
    show(state)


def demo_path(state: AppState, goal: int = 0, n: int = 121) -> Array:
    """A closed loop of targets the arm can follow, starting at the goal's site: (n, 3).

    The site's positions along the joint loop ``q(s) = q₀ + a₁ sin(2πs)·v₁ + a₂ (1 − cos 2πs)·v₂``
    (s ∈ [0, 1], clipped to the limits), v₁, v₂ the two leading right singular vectors of the
    site's position Jacobian over the DOF that move no other goal's site (and are not locked),
    a_i sized so the site moves about a fifth of the model's size — reachable by construction.
    """
    from app.view import model_scale

    m = state.model
    g = state.goals[goal]
    site = m.site_index(g.site or 0)
    use = m.dof_mask[m.site_body[site]].copy()
    for i, other in enumerate(state.goals):
        if i != goal and other.site is not None and other.site != g.site:
            use &= ~m.dof_mask[m.site_body[m.site_index(other.site)]]
    for name in state.locked:
        if name in m.dof_names:
            use[m.dof_names.index(name)] = False
    if not use.any():
        raise InputError(f"goal {g.label!r}: no free DOF moves its site alone; no demo path")
    J = site_jacobian(m, forward_kinematics(m, state.q), site)[:3] * use
    _, S, Vt = np.linalg.svd(J)
    r = 0.2 * model_scale(m)
    s = np.linspace(0.0, 1.0, n)
    Q = np.tile(state.q, (n, 1))
    for k, wave in ((0, np.sin(2 * np.pi * s)), (1, 1.0 - np.cos(2 * np.pi * s))):
        if k < len(S) and S[k] > 1e-6 * S[0]:
            Q += np.outer(wave * min(r / S[k], 0.6), Vt[k])
    Q = m.clip_to_limits(Q)
    return site_positions(m, forward_kinematics(m, Q), [site])[:, 0]


def trails(state: AppState, rgb_target: tuple, rgb_tip: tuple) -> list:
    """What the 3D view draws for an open timeline: the target path with the current frame
    marked, and the path the end effector actually takes (the solved poses)."""
    tl = current(state)
    if tl is None or not state.ui.show_timeline:
        return []
    g = state.goals[tl.goal]
    site = state.model.site_index(g.site or 0)
    Q = tl.dense if tl.dense is not None else tl.poses
    tip = site_positions(state.model, forward_kinematics(state.model, Q), [site])[:, 0]
    k_tip = round(tl.t / tl.duration * (len(Q) - 1)) if tl.duration > 0 else 0
    return [(tl.path, rgb_target, tl.frame), (tip, rgb_tip, k_tip)]


def apply_action(state: AppState, act: object) -> None:
    """The update step's branch for :data:`app.actions.TIMELINE_ACTIONS` (errors become the
    status line; the scene is kept)."""
    from app import actions as A

    match act:
        case A.SetTimeline(path, duration, goal, fit, max_joint_step):
            set_timeline(state, build(state, path, duration, goal, fit, max_joint_step))
        case A.TimelinePlay(on, loop):
            play(state, on, loop)
        case A.TimelineSeek(t):
            seek(state, t)
        case A.ClearTimeline():
            clear(state)
