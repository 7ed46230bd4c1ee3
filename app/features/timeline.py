"""The timeline: a target trajectory over time, solved per frame, played and scrubbed.

The lecture's ``scene-over-time`` (an animation is a scene(t); IK poses the figure frame by frame),
``smoothness`` (control points as DOF) and ``constrained-interpolation`` slides. A trajectory is
``n`` target positions ``p_0 … p_{n−1}`` for one goal at equal time steps ``h = duration / (n − 1)``
(frame k at ``t_k = k·h``); a path given by fewer points than :data:`FRAMES_PER_SECOND` per
second (a lesson's few key positions) is sampled along its polyline at that rate first. The
scene's other goals stay as they are (planted feet stay planted). Two fits, both from
:mod:`ikcore.trajectory` (one implementation):

* ``"track"``: :func:`ikcore.trajectory.track` solves frame after frame, each *warm-started*
  from the previous frame's answer (the first from the current pose), each within a per-solve
  time budget (the interactive one, or :data:`TRACK_BUDGET_S` shared by the frames when that is
  smaller), optionally with a bound on the joint change per frame. The pose shown at time t is
  frame ``round(t / h)``'s answer.
* ``"spline"``: :func:`ikcore.trajectory.fit_spline` fits the K control points of a cubic joint
  B-spline ``q(s) = Σ B_k(s) c_k`` so that ``q(t_k / duration)`` meets the targets of (at most
  :data:`SPLINE_SAMPLES` of) the frames, within :data:`SPLINE_BUDGET_S`; the pose shown at time
  t is the curve at ``s = t / duration`` (smooth between the frames) and the target the path
  interpolated linearly.

Playback (:func:`advance`) moves t by the frame's ``dt`` (never a clock), so a replay or a test
sees exactly the same frames. A drag can be recorded too (:func:`record`): each frame of the
drag adds the target's position at the drag's time (the same dt), and letting go opens it. While a timeline is open the pose and the moving goal's target are
the current frame's; the solver panel shows the goals checked at that pose (not a fresh solve).
:func:`clear` restores the pose and target from before the timeline.

The figures shown: the per-frame error (m) at every frame, how many frames meet the goals (every
goal checked by FK at that frame's pose, not taken from the fit's own report), the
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

from app.base import solving
from app.base.model_scale import model_scale
from app.base.state import AppState
from ikcore import InputError, forward_kinematics, site_jacobian, site_positions
from ikcore.problem import Goal, GoalKind, Problem, Status, goal_residuals, stack_goals
from ikcore.trajectory import SplineParams, TrackParams, bspline_basis, fit_spline, track

Array = NDArray[np.float64]

FITS = ("track", "spline")
"""the fits a timeline offers (see the module docstring)."""
FRAMES_PER_SECOND = 30
"""a path with fewer points per second (a lesson's few key positions) is sampled at this rate."""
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
"""frames a recorded drag needs to become a trajectory."""


def goal_at(goal: Goal, p: Array) -> Goal:
    """``goal`` with its target position moved to ``p`` (3,) (a pose goal keeps its rotation)."""
    if goal.kind is GoalKind.POSE:
        T = np.array(goal.target, dtype=float)
        T[:3, 3] = p
        return goal.with_target(T)
    return goal.with_target(p)


def set_goal_position(state: AppState, goal: int, p: np.ndarray) -> None:
    """Move goal ``goal``'s target to ``p`` (3,) m (:func:`goal_at`); a point that is not finite is
    refused on the status line."""
    if not np.all(np.isfinite(p)):
        state.message = "target ignored: not a finite point"
        return
    new = goal_at(state.goals[goal], p)
    goals = list(state.goals)
    goals[goal] = new
    state.goals = tuple(goals)


@dataclass
class Timeline:
    """A target trajectory and its solved poses (``state.timeline``). Shapes: n samples, nq DOF."""

    path: Array
    """(n, 3) the goal's target at each frame (m): the given path, sampled at
    :data:`FRAMES_PER_SECOND` when it had fewer points (:func:`resample`)."""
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
    keys: Array = field(default_factory=lambda: np.zeros((0, 3)))
    """(k, 3) the path as given (the frames are sampled from it)."""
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


@dataclass
class Recording:
    """A drag being recorded into a trajectory (``state.timeline`` while armed): every frame
    of the next drag adds the dragged target's position at the drag's own time (the frames' dt);
    letting go opens the timeline of that path (:func:`finish_recording`)."""

    goal: int | None = None
    """the goal being dragged (the first drag's)."""
    q_start: Array | None = None
    """the pose before the drag (the track starts there)."""
    times: list = field(default_factory=list)
    points: list = field(default_factory=list)
    clock: float = 0.0
    """seconds of drag recorded so far."""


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


def resample(keys: Array, duration: float) -> Array:
    """The frames of a path given by ``keys`` (k, 3) at equal time steps over ``duration`` s: the
    keys themselves when they are at least :data:`FRAMES_PER_SECOND` per second, else the
    polyline through them sampled at that rate (linear in time, every key kept as a frame when
    the rate allows it): (n, 3)."""
    k = len(keys)
    if k >= duration * FRAMES_PER_SECOND:
        return keys.copy()
    per = max(math.ceil(duration * FRAMES_PER_SECOND / (k - 1)), 1)  # frames per key interval
    n = min((k - 1) * per + 1, MAX_FRAMES)
    x = np.linspace(0.0, k - 1, n)
    return np.stack([np.interp(x, np.arange(k), keys[:, c]) for c in range(3)], axis=1)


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
    keys, d, gi, ft = check_path(state, path, duration, goal, fit)
    P = resample(keys, d)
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
    tl.keys = keys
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


def record(state: AppState, on: bool) -> None:
    """Arm the recording of the next drag (``on``), or stop: a recorded path (2 points or more)
    becomes the timeline, otherwise nothing changes."""
    if on:
        if isinstance(state.timeline, Timeline):
            clear(state)
        state.timeline = Recording()
        state.ui.show_timeline = True
        state.message = "recording: drag a target; letting go opens its path as a timeline"
        return
    finish_recording(state)


def finish_recording(state: AppState) -> None:
    """Turn the recorded drag into a timeline ("track", from the pose before the drag)."""
    rec = state.timeline
    if not isinstance(rec, Recording):
        return
    state.timeline = None
    if rec.goal is None or len(rec.points) < RECORD_MIN_FRAMES or rec.clock <= 0:
        state.message = "recording stopped: no drag was recorded"
        return
    times = np.asarray(rec.times, dtype=float)
    pts = np.asarray(rec.points, dtype=float)
    duration = float(times[-1] - times[0]) if times[-1] > times[0] else rec.clock
    n = int(min(max(round(duration * FRAMES_PER_SECOND) + 1, 2), MAX_FRAMES))
    t = np.linspace(times[0], times[0] + duration, n)
    path = np.stack([np.interp(t, times, pts[:, c]) for c in range(3)], axis=1)
    if rec.q_start is not None and rec.q_start.shape == state.q.shape:
        state.q = rec.q_start.copy()  # the track starts where the drag started
    goals = list(state.goals)
    goals[rec.goal] = goal_at(goals[rec.goal], path[0])
    state.goals = tuple(goals)
    set_timeline(state, build(state, path, duration, rec.goal, "track"))


def _record_frame(state: AppState, rec: Recording, dt: float) -> None:
    if state.drag is None:
        if rec.points:  # the drag ended: its path becomes the timeline
            finish_recording(state)
        return
    goal = state.drag.goal
    if rec.goal is None:
        rec.goal = goal
        # the pose before the drag: BeginDrag put it on the undo stack
        rec.q_start = state.undo_stack[-1].q.copy() if state.undo_stack else state.q.copy()
    if goal != rec.goal:
        return
    rec.times.append(rec.clock)
    rec.points.append(state.target_position(goal))
    rec.clock += max(float(dt), 0.0)


def playing(state: AppState) -> bool:
    """True while a timeline plays (the playground then refreshes the solution ghosts less often,
    as during a drag)."""
    tl = state.timeline
    return isinstance(tl, Timeline) and tl.playing


def advance(state: AppState, dt: float) -> None:
    """Per frame: move a playing timeline on by the frame's ``dt`` seconds and show that frame."""
    if isinstance(state.timeline, Recording):
        _record_frame(state, state.timeline, dt)
        return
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


TRAIL_POINTS = 33
"""points a drawn path keeps (each is a dot in the 3D view; the software renderer pays per dot)."""


def _thin(points: Array, n: int = TRAIL_POINTS) -> Array:
    """Every few points of a polyline, its ends kept: at most ``n``."""
    if len(points) <= n:
        return points
    return points[np.unique(np.linspace(0, len(points) - 1, n).round().astype(int))]


def trails(state: AppState, rgb_target: tuple, rgb_tip: tuple) -> list:
    """What the 3D view draws for an open timeline (as trails: points, colour, marked point):
    the target path and the path the end effector actually takes (the solved poses, the
    spline's dense curve), each thinned to :data:`TRAIL_POINTS`; the current frame is where the
    target and the arm are."""
    tl = current(state)
    if tl is None or not state.ui.show_timeline:
        return []
    g = state.goals[tl.goal]
    site = state.model.site_index(g.site or 0)
    Q = _thin(tl.dense if tl.dense is not None else tl.poses)
    tip = site_positions(state.model, forward_kinematics(state.model, Q), [site])[:, 0]
    return [(_thin(tl.path), rgb_target, None), (tip, rgb_tip, None)]


def apply_action(state: AppState, act: object) -> None:
    """The update step's branch for :data:`app.base.actions.TIMELINE_ACTIONS` (errors become the
    status line; the scene is kept)."""
    from app.base import actions as A

    match act:
        case A.SetTimeline(path, duration, goal, fit, max_joint_step):
            set_timeline(state, build(state, path, duration, goal, fit, max_joint_step))
        case A.TimelinePlay(on, loop):
            play(state, on, loop)
        case A.TimelineSeek(t):
            seek(state, t)
        case A.ClearTimeline():
            if isinstance(state.timeline, Recording):
                state.timeline = None
            clear(state)
        case A.TimelineRecord(on):
            record(state, on)
