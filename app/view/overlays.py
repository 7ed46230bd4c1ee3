"""What ``ikcore.analysis`` adds to the view: the reachable region, every solution of the
target, the manipulability ellipsoid — computed only when their inputs change (cached).

* Workspace: planar models get a filled translucent region with its outline in the x–z plane
  (exact annulus cut by limits for the 2-link arm, a sampled map otherwise); spatial models get
  the section of a sampled voxel map by the vertical plane through the base and the target.
  Keyed by (model, use_limits) and, for the section, the target's bearing.
* Solutions: :func:`ikcore.analysis.find_solutions` for the scene's whole problem (every goal,
  its tolerances and locked joints: a ghost meets every goal, not only the first), recomputed
  when a target moves, always with a time budget (a live window's is small so a drag stays
  smooth; the Solutions tab says when it ran out).
* Ellipsoid: the positional velocity ellipsoid of the selected goal's site at the current pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from app.base.model_scale import model_scale
from app.base.palette import DARK
from app.base.state import AppState
from ikcore import IkError
from ikcore import analysis as an
from ikcore.problem import GoalKind

F32 = NDArray[np.float32]

REGION_RGBA = DARK.region
OUTLINE_RGBA = DARK.outline
ELLIPSOID_RGBA = DARK.ellipsoid
SOLUTION_BUDGET_S = 0.01
"""seconds of multi-start refinement allowed per recomputation in a live window (the frame is
16.7 ms; while a drag moves the target the search waits, see :meth:`OverlayCache.solution_set`)."""
DRAG_HOLD_FRAMES = 3
"""frames in a row a drag's target must hold still before the solution search runs (~0.1 s at
30 fps): pointer events come slower than frames in a slow drag (xdotool at 33 Hz against a
~30 fps humanoid window), so one unchanged frame is no pause — a search on each such frame cost
the drag 16-21 ms every few frames (29 → 23 fps in the real window)."""
SEARCH_CONTINUATIONS = 8
"""times a solution search cut short by its time budget (:attr:`SolutionSet.timed_out`: on a
loaded machine the live 10 ms can end it before slow seeds converge) is continued on the next
frames while the problem holds still: each continuation refines the solutions found so far as
seeds plus fresh random ones (another seed of the generator), so ghosts missing after a release
appear over the following idle frames; bounded so a machine that can never finish does not
spend every idle frame's budget on it."""
HEADLESS_SOLUTION_BUDGET_S = 1.0
"""the same bound for headless renders and tests: large enough that it does not bite on the
presets (results stay reproducible), small enough that no scene can hang a render."""
NOT_SAMPLED_RGBA = DARK.not_sampled
"""empty cells whose reachability is unknown (not sampled, not settled by IK): faint grey."""
VERIFY_BUDGET_S = 1.0
"""seconds a live window spends settling a sampled map's empty cells by IK (once per model and
limits switch; a moving slice checks only its holes); what is left is drawn "not sampled"."""
SAMPLING_BUDGET_S = 1.0
"""seconds a live window spends sampling a workspace map (fewer samples when it runs out: the
map says how many; its empty cells are then settled by IK or drawn "not sampled")."""
DRAG_VERIFY_BUDGET_S = 0.0
"""while a target is dragged, the seconds a live window spends settling a new section's holes
(the section follows the target's bearing, a new one every 2°; settling costs tens of ms even
when its budget is tiny, so none): the holes are drawn "not sampled" until the drag stops, when
the section shown is settled with :data:`VERIFY_BUDGET_S`."""
SLICES_KEPT = 180
"""sections kept per model (one per 2° of bearing): dragging back and forth reuses them."""
HEADLESS_SAMPLING_BUDGET_S = 20.0
HEADLESS_VERIFY_BUDGET_S = 10.0
"""the same bound headless (the presets finish within it, so renders stay reproducible)."""
GHOST_LIMITS_RGB = DARK.ghost_limits
"""tint of a ghost whose configuration violates the joint limits (drawn fainter, dashed)."""


@dataclass
class Overlay:
    """Geometry for the draw list: translucent triangles, lines, points (spheres)."""

    tri_vertices: F32 = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    tri_rgba: F32 = field(default_factory=lambda: np.zeros((0, 4), np.float32))
    lines: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    line_rgba: tuple[float, float, float, float] = OUTLINE_RGBA
    voxels: an.ReachVoxels | None = None
    """spatial models: the sampled voxel map, shown as a section through the target."""
    _segments: np.ndarray | None = field(default=None, repr=False, compare=False)

    def segments(self) -> np.ndarray:
        """:attr:`lines` as one (K, 2, 3) float32 array (made once: the overlay is cached and
        drawn every frame)."""
        if self._segments is None or len(self._segments) != len(self.lines):
            self._segments = np.asarray(self.lines, dtype=np.float32).reshape(-1, 2, 3)
        return self._segments


def _mask_triangles(mask: np.ndarray, u0: float, v0: float, h: float, to_world) -> F32:  # type: ignore[no-untyped-def]
    """Triangles (6 vertices per horizontal run of reachable cells) covering a boolean grid.

    Runs are found for the whole grid at once: padded with a False column on each side, a run
    starts where a row steps False → True and ends where it steps True → False; row-major order
    pairs each start with its end."""
    m = np.asarray(mask, dtype=bool)
    padded = np.zeros((m.shape[0], m.shape[1] + 2), dtype=bool)
    padded[:, 1:-1] = m
    step = padded[:, 1:].astype(np.int8) - padded[:, :-1].astype(np.int8)
    rows, starts = np.nonzero(step == 1)
    _, ends = np.nonzero(step == -1)
    if not len(rows):
        return np.zeros((0, 3), np.float32)
    ua, ub = u0 + starts * h, u0 + ends * h
    va, vb = v0 + rows * h, v0 + (rows + 1) * h
    uv = np.stack(
        [
            np.stack([ua, va], 1),
            np.stack([ub, va], 1),
            np.stack([ub, vb], 1),
            np.stack([ua, va], 1),
            np.stack([ub, vb], 1),
            np.stack([ua, vb], 1),
        ],
        axis=1,
    ).reshape(-1, 2)
    return np.asarray(to_world(uv), dtype=np.float32)


def _polyline_lines(polys: list[np.ndarray], to_world) -> list[tuple[np.ndarray, np.ndarray]]:  # type: ignore[no-untyped-def]
    out = []
    for poly in polys:
        P = np.asarray(to_world(np.asarray(poly, dtype=float)))
        out.extend((P[k], P[k + 1]) for k in range(len(P) - 1))
    return out


def _map_overlay(m: an.ReachMap2D, unknown: np.ndarray) -> Overlay:
    """Translucent reachable cells with their outline, and the ``unknown`` cells in grey."""
    tris = _mask_triangles(m.reachable, m.extent[0], m.extent[2], m.cell_size, m.to_world)
    grey = _mask_triangles(unknown & ~m.reachable, m.extent[0], m.extent[2], m.cell_size, m.to_world)
    rgba = np.concatenate(
        [
            np.tile(np.float32(REGION_RGBA), (len(tris), 1)),
            np.tile(np.float32(NOT_SAMPLED_RGBA), (len(grey), 1)),
        ]
    )
    verts = np.concatenate([tris, grey]) if len(grey) else tris
    return Overlay(verts, rgba.reshape(-1, 4), _polyline_lines(m.outline, m.to_world))


def workspace_overlay(
    state: AppState,
    verify_budget: float = HEADLESS_VERIFY_BUDGET_S,
    sampling_budget: float = HEADLESS_SAMPLING_BUDGET_S,
) -> Overlay:
    """The reachable region of the first goal's site (see the module docstring). A sampled planar
    map's empty cells are settled by IK first (:func:`ikcore.analysis.verify_empty_cells`,
    within ``verify_budget`` s): a cell IK reaches is drawn reachable, one left unknown grey."""
    model = state.model
    goal = next((g for g in state.goals if g.site is not None), None)
    if goal is None:
        return Overlay()
    ws = an.workspace(model, goal.site, use_limits=state.use_limits, time_budget=sampling_budget)
    if isinstance(ws, an.TwoLinkRegion):
        r = ws.r_max * 1.02
        n = 220
        h = 2 * r / n
        u = -r + (np.arange(n) + 0.5) * h
        U, V = np.meshgrid(u, u)
        pts = np.stack([U.ravel() + ws.base[0], V.ravel() + ws.base[1]], axis=1)
        mask = ws.contains(pts).reshape(n, n)

        def to_world(uv: np.ndarray) -> np.ndarray:
            return np.stack([uv[..., 0], np.full(uv.shape[:-1], ws.y), uv[..., 1]], axis=-1)

        tris = _mask_triangles(mask, -r + ws.base[0], -r + ws.base[1], h, to_world)
        lines = _polyline_lines(ws.outline(), to_world)
        return Overlay(tris, np.tile(np.float32(REGION_RGBA), (len(tris), 1)), lines)
    if isinstance(ws, an.ReachMap2D):
        m = an.verify_empty_cells(
            model, goal.site, ws, use_limits=state.use_limits, rng=2, time_budget=verify_budget
        )
        return _map_overlay(m, m.not_sampled)
    return Overlay(voxels=ws)


def slice_overlay(
    voxels: an.ReachVoxels,
    target: np.ndarray,
    state: AppState | None = None,
    verify_budget: float = HEADLESS_VERIFY_BUDGET_S,
) -> Overlay:
    """A spatial arm's reachable set cut by the vertical plane through the base axis and the
    target: a translucent region with its outline (the section a person can read). With a
    ``state``, the section's holes (empty cells inside the region) are settled by IK within
    ``verify_budget`` s: reached ones are filled, unknown ones grey (all grey when the budget is
    0: nothing is settled)."""
    d = np.array([target[0], target[1], 0.0])
    n = (
        np.array([0.0, 1.0, 0.0])
        if np.linalg.norm(d) < 1e-6
        else np.cross([0.0, 0.0, 1.0], d / np.linalg.norm(d))
    )
    sm = voxels.slice_map(plane_origin=(0.0, 0.0, 0.0), plane_normal=n, thickness=3 * voxels.voxel_size)
    if state is None or not state.goals or state.goals[0].site is None:
        return _map_overlay(sm, np.zeros(sm.shape, dtype=bool))
    if verify_budget <= 0.0:  # nothing settled (a drag in progress): every hole is "not sampled"
        return _map_overlay(sm, an.enclosed_cells(sm.counts == 0))
    site = next(g.site for g in state.goals if g.site is not None)
    sm = an.verify_empty_cells(
        state.model, site, sm, use_limits=state.use_limits, rng=2, time_budget=verify_budget, holes_only=True
    )
    return _map_overlay(sm, sm.not_sampled & an.enclosed_cells(sm.counts == 0))


@dataclass
class OverlayCache:
    """Per-view cache of the analysis overlays (owned by the Playground, not global)."""

    _ws_key: tuple | None = None
    _ws: Overlay | None = None
    _slices: dict = field(default_factory=dict)
    """section overlays of the current workspace by bearing bin: (Overlay, fully settled)."""
    time_budget: float = HEADLESS_SOLUTION_BUDGET_S
    """seconds per multi-start recomputation: :data:`HEADLESS_SOLUTION_BUDGET_S` headless (the
    presets finish well within it, so results stay reproducible); a live window sets
    :data:`SOLUTION_BUDGET_S` so a drag stays smooth."""
    verify_budget: float = HEADLESS_VERIFY_BUDGET_S
    """seconds for settling a sampled map's empty cells (:data:`VERIFY_BUDGET_S` live)."""
    sampling_budget: float = HEADLESS_SAMPLING_BUDGET_S
    """seconds for sampling a workspace map (:data:`SAMPLING_BUDGET_S` live)."""
    drag_verify_budget: float | None = None
    """seconds for settling a new section's holes while a target is dragged
    (:data:`DRAG_VERIFY_BUDGET_S` live); ``None`` = :attr:`verify_budget` (headless renders stay
    reproducible)."""
    _sol_key: tuple | None = None
    _seen_key: tuple | None = None
    """the problem's key at the previous :meth:`solution_set` call (did it move since?)."""
    _still_frames: int = 0
    """frames in a row whose problem equalled the previous frame's (a drag's pointer at rest)."""
    _continuations: int = 0
    """continuations of the current problem's timed-out search so far (:data:`SEARCH_CONTINUATIONS`)."""
    solutions: an.SolutionSet | None = None
    stale: bool = False
    """:attr:`solutions` was found for an earlier problem (the search waits while a drag moves
    the target: see :meth:`solution_set`); the view draws no ghosts from it."""
    error: str = ""

    def workspace(self, state: AppState) -> Overlay:
        """The workspace overlay, recomputed when the model or the limits switch change."""
        # the model itself, not its id: the key keeps it alive, so a later model cannot reuse
        # the id and be shown an earlier scene's workspace (models compare by identity)
        key = (state.model, state.use_limits)
        if key != self._ws_key:
            self._slices = {}
            try:
                self._ws = workspace_overlay(state, self.verify_budget, self.sampling_budget)
                self.error = ""
            except IkError as exc:
                self._ws, self.error = Overlay(), f"workspace: {exc}"
            self._ws_key = key
        ws = self._ws or Overlay()
        if ws.voxels is None:
            return ws
        target = state.target_position(state.draggable_goals()[0]) if state.draggable_goals() else np.zeros(3)
        az = round(math.degrees(math.atan2(target[1], target[0])) / 2.0)  # a new section every 2°
        dragging = state.drag is not None and self.drag_verify_budget is not None
        kept = self._slices.get(az)
        if kept is None or (not kept[1] and not dragging):  # new, or settled once the drag stops
            budget = self.drag_verify_budget if dragging else self.verify_budget
            if len(self._slices) >= SLICES_KEPT:
                self._slices.pop(next(iter(self._slices)))
            kept = self._slices[az] = (slice_overlay(ws.voxels, target, state, budget), not dragging)
        return kept[0]

    def solution_set(self, state: AppState, *, wait_while_moving: bool = False) -> an.SolutionSet | None:
        """Every distinct solution of the scene's problem (all its goals), recomputed when a
        target, a goal, the limits switch or the locked joints change.

        ``wait_while_moving`` (a drag): while the problem changes from frame to frame, the
        multi-start search waits (it costs 12-22 ms on the Panda and the humanoid even with a
        10 ms budget: a third of every drag frame when it ran every third frame) and the last set
        is returned with :attr:`stale` set: it was found for an earlier target, so the view
        must not draw it as this target's solutions. The search runs on the first frame the
        problem has held still for :data:`DRAG_HOLD_FRAMES` frames (the pointer pauses) and when
        the drag ends. A closed-form set (``method == "analytic"``: ~1 ms on the 2-link arm, no
        multi-start) is recomputed every frame.

        A search its time budget cut short (:attr:`SolutionSet.timed_out`) is continued on the
        following calls for the same problem (idle frames), up to :data:`SEARCH_CONTINUATIONS`
        times: the solutions found so far seed it with fresh random seeds, and a continuation
        that finds fewer keeps the earlier set (nothing drawn disappears)."""

        self.stale = False
        if not any(g.kind in (GoalKind.POSITION, GoalKind.POSE, GoalKind.ORIENTATION) for g in state.goals):
            return None
        goals_key = tuple(
            (
                g.kind,
                g.site,
                g.other_site,
                g.axes,
                g.loop_pose,
                g.weight,
                g.priority,
                g.hard,
                np.asarray(g.target).tobytes(),
            )
            for g in state.goals
        )
        settings = dict(state.scene.settings) if state.scene is not None else {}
        tols = (settings.get("tol_position"), settings.get("tol_orientation"))
        key = (state.model, state.use_limits, goals_key, state.locked, tols)
        self._still_frames = 0 if key != self._seen_key else self._still_frames + 1
        self._seen_key = key
        if key == self._sol_key:
            sols = self.solutions
            if sols is not None and sols.timed_out and self._continuations < SEARCH_CONTINUATIONS:
                self._continuations += 1
                self._search(state, rng=self._continuations)
            return self.solutions
        if (
            wait_while_moving
            and self._still_frames < DRAG_HOLD_FRAMES
            and self.solutions is not None
            and self.solutions.method != "analytic"
            and self.solutions.problem.model is state.model
        ):
            self.stale = True
            return self.solutions
        self._sol_key = key
        self._continuations = 0
        self._search(state, rng=0)
        return self.solutions

    def _search(self, state: AppState, rng: int) -> None:
        """One multi-start search for ``state``'s problem into :attr:`solutions`, seeded with the
        solutions of the last search (``rng``: the random seeds' generator seed). A continuation
        (``rng`` > 0, same problem) that finds fewer solutions than the set it continues keeps
        that set, still marked timed out."""
        from app.base import solving  # late: solving imports the state module this one does

        before = self.solutions
        try:
            problem = solving.make_problem(state)
            seeds = before.Q if before is not None and before.count else None
            if seeds is not None and seeds.shape[1] != state.model.nq:
                seeds = None
            found = an.find_solutions(
                problem, state.q, n_seeds=64, rng=rng, seeds=seeds, time_budget=self.time_budget
            )
        except IkError as exc:
            self.solutions, self.error = None, f"solutions: {exc}"
            return
        if rng > 0 and before is not None and found.count < before.count:
            return  # a continuation cut shorter than the search it continues: keep what was found
        self.solutions = found


@dataclass(frozen=True)
class Ghost:
    """A solution drawn as a ghost: its configuration, whether it keeps the joint limits, and
    its row in the Solutions tab (1-based)."""

    q: np.ndarray
    limits_ok: bool = True
    number: int = 0
    rgb: tuple[float, float, float] | None = None
    """its colour (a raced solver's, :func:`app.features.race.race_colour`); None = the next ghost colour."""

    @property
    def label(self) -> str:
        """What the 3D view writes next to the ghost."""
        return f"solution {self.number}" + ("" if self.limits_ok else ": violates limits")


def ghost_poses(sols: an.SolutionSet | None, q_current: np.ndarray, max_ghosts: int = 6) -> list[Ghost]:
    """The solutions to draw as ghosts: every distinct one that meets every goal, except the one
    the arm is in. A branch outside the joint limits stays, flagged (drawn distinctly)."""
    if sols is None:
        return []
    out = []
    for k, s in enumerate(sols.solutions):
        if not s.converged:
            continue
        if an.config_distance(sols.problem.model, s.q, q_current) < 5 * max(
            sols.cluster_tol, an.DEFAULT_CLUSTER_TOL
        ):
            continue
        out.append(Ghost(np.asarray(s.q), bool(s.limits_ok), k + 1))
        if len(out) == max_ghosts:
            break
    return out


ELLIPSOID_SIZE = 0.5
"""the drawn ellipsoid's largest semi-axis, in units of the model's scale (its shape is drawn,
not its absolute size: :func:`ellipse_lines`)."""


def ellipse_lines(state: AppState) -> np.ndarray:
    """The manipulability (velocity) ellipsoid at the selected goal's site as three ellipses:
    (K, 2, 3) segment end points (K = 0 without a goal site)."""
    goal = state.goals[min(state.selected_goal, len(state.goals) - 1)] if state.goals else None
    if goal is None or goal.site is None:
        return np.zeros((0, 2, 3))
    m = an.manipulability(state.model, state.q, goal.site)
    c = np.asarray(m.centre)

    radii = np.asarray(m.ellipsoid_radii, dtype=float)
    scale = ELLIPSOID_SIZE * model_scale(state.model) / max(float(radii.max()), 1e-9)
    axes = np.asarray(m.ellipsoid_axes, dtype=float) * (radii * scale)
    t = np.linspace(0.0, 2 * math.pi, 49)
    out = []
    for a, b in ((0, 1), (1, 2), (0, 2)):
        P = c + np.outer(np.cos(t), axes[:, a]) + np.outer(np.sin(t), axes[:, b])
        out.append(np.stack([P[:-1], P[1:]], axis=1))
    return np.concatenate(out)
