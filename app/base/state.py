"""The playground's state: plain data, changed only by :func:`app.loop.update.apply`.

Everything the frame draws is read from an :class:`AppState`; the UI and the input mapping never
change it directly — they emit actions (:mod:`app.base.actions`). No module-level mutable globals:
a test (or a second window) makes its own state.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.base.camera import OrbitCamera
from ikcore import Model
from ikcore.io.scene import Scene
from ikcore.problem import Goal, GoalKind, SolveResult

Array = NDArray[np.float64]

UNDO_LIMIT = 200
"""undo entries kept (the oldest are dropped)."""

INTERACTIVE_TIME_BUDGET = 1.0
"""seconds one interactive solve may take (Solve, opening a scene, a solver or goal change, step
mode): a solve that runs out ends with status TIME_BUDGET and the solver panel says so; the
window never waits longer than this for one solve. A scene's smaller ``settings.time_budget``
wins."""
DRAG_TIME_BUDGET = 0.1
"""the same bound for each frame of a drag (warm-started from the last frame's answer, so a
solve cut short goes on next frame): the window keeps ≥ 10 fps whatever the scene."""


@dataclass
class DragState:
    """A target being dragged with the mouse: it moves on a plane through its start point."""

    goal: int
    plane_point: Array
    plane_normal: Array
    grab_offset: Array
    """target position minus the point the mouse ray hit when the drag began."""


@dataclass
class Snapshot:
    """What undo / redo restore: the edited parts of a scene."""

    q: Array
    goals: tuple[Goal, ...]
    solver: str
    solver_params: dict[str, Any]
    model: Model | None = None
    locked: tuple[str, ...] = ()
    rest_weight: float = 0.0


@dataclass
class Stepper:
    """Step mode: the solver's states, one per iteration, to go back and forth through.

    ``history[0]`` is the state at the start pose; ``index`` is the iteration shown.
    """

    history: list[Any]
    index: int = 0

    @property
    def current(self) -> Any:
        """The :class:`ikcore.solvers.SolverState` shown."""
        return self.history[self.index]


@dataclass
class UiToggles:
    """What is shown. Every toggle has a menu item or a key."""

    show_workspace: bool = True
    show_solutions: bool = True
    show_frames: bool = False
    show_com: bool = False
    show_help: bool = False
    show_solver_panel: bool = True
    show_model_panel: bool = True
    show_jacobian_panel: bool = False
    keep_branch: bool = False
    panels: bool = True
    step_mode: bool = False
    race: bool = False
    gizmo_translate: bool = False
    """the target gizmo shows translate arrows (else rotate rings)."""
    fullscreen: bool = False
    """the window covers its monitor (F11; the window host follows this toggle)."""
    show_big_plot: bool = False
    """the convergence plot enlarged over the 3D view."""
    present: bool = False
    """presentation mode (P): the projector palette, large text, a toolbar instead of the side
    panels (see :mod:`app.base.palette` and :func:`app.ui.bars.toolbar`)."""
    # -- the lecture's overlays and panels (lesson mode; each also has a menu item) --
    show_angles: bool = False
    """angle arcs with θᵢ and their values at the pins, link lengths lᵢ beside the links."""
    show_error: bool = False
    """the target p and the error vector e = goal − current at the end effector."""
    show_jacobian_columns: bool = False
    """the Jacobian's columns ∂p/∂θᵢ as arrows at the end effector."""
    show_formulas: bool = False
    """the formula panel: the lecture's formulas with today's numbers substituted."""
    show_section: bool = False
    """the analysis window's 1-D configuration-space section θ(c) = θ₀ + c·θ*."""
    show_timeline: bool = False
    """the timeline: a target trajectory over time, played and scrubbed, solved per frame."""
    naive_jacobian: bool = False
    """compare the naive concatenation of local Jacobians with the world-frame composition."""
    ball_small_rotation: bool = False
    """compare a ball joint's small-rotation Jacobian −[p]× with the exact derivative."""
    skeleton: bool = False
    """draw the robot as its skeleton (capsules and joint glyphs) instead of its meshes (K)."""


@dataclass
class AppState:
    """The whole state of one playground session."""

    scene_name: str
    description: str
    model: Model
    goals: tuple[Goal, ...]
    q: Array
    solver: str
    solver_params: dict[str, Any]
    camera: OrbitCamera
    ui: UiToggles = field(default_factory=UiToggles)
    framed_for: tuple | None = None
    """(framebuffer width, height, 3D-view rectangle) the camera was last framed for (see
    :mod:`app.view.framing`); ``None`` frames it at the next frame (a new scene, Reset view)."""
    result: SolveResult | None = None
    stepper: Stepper | None = None
    """set while step mode is on (see :attr:`UiToggles.step_mode`)."""
    drag: DragState | None = None
    hovered_goal: int | None = None
    selected_goal: int = 0
    message: str = ""
    """last status / error line shown in the status bar (errors never crash the app)."""
    error: str = ""
    """a problem the user should see in a popup (bad file, broken solver); cleared when dismissed."""
    undo_stack: list[Snapshot] = field(default_factory=list)
    redo_stack: list[Snapshot] = field(default_factory=list)
    dirty: bool = False
    revision: int = 0
    """counts edits (the autosave writes when it changed)."""
    solve_ms: float = 0.0
    frame_ms: float = 0.0
    frame_count: int = 0
    use_limits: bool = True
    rest_weight: float = 0.0
    """strength of the rest-pose prior (null space of the goals); 0 = off."""
    locked: tuple[str, ...] = ()
    """names of q entries that never move while solving (``model.dof_names``)."""
    screenshot_requested: str | None = None
    clip_requested: Any = None
    """an :class:`app.base.actions.ExportClip` the window host renders over the next frames."""
    figure_requested: Any = None
    """an :class:`app.loop.export.Figure` the window host draws and saves after this frame."""
    recording: str | None = None
    """the session file being recorded (``--record``; shown in the status bar), None when not."""
    scene: Scene | None = None
    """the scene file this state was opened from (kept for saving: model reference, settings)."""
    scene_path: str | None = None
    """where Save writes (None until the user chose a file)."""
    quit_asked: bool = False
    """the unsaved-edits question is showing."""
    quit_now: bool = False
    """the host should close the window after this frame."""
    recovery_offer: str | None = None
    """path of an autosaved scene found at start, offered for restoring."""
    race: dict[str, SolveResult] = field(default_factory=dict)
    """race mode: each solver's result on the current target (empty when off)."""
    race_start: np.ndarray | None = None
    """the pose the current race started from (:func:`app.base.solving.run_race`)."""
    race_step: int | None = None
    """race playback: the iteration every raced solver is shown at (None = their answers)."""
    race_playing: bool = False
    race_clock: float = 0.0
    """seconds of playback since iteration 0 (see :mod:`app.features.race`)."""
    time_budget: float = INTERACTIVE_TIME_BUDGET
    """seconds one interactive solve may take (see :func:`app.base.solving.time_budget`)."""
    drag_time_budget: float = DRAG_TIME_BUDGET
    """seconds one drag frame's solve may take."""
    pose_check: Any = None
    """an :class:`app.base.solving.PoseCheck` when the pose was set without a solve (ghost click,
    undo, joint slider): what the solver panel shows instead of a solve result."""
    branch_note: str = ""
    """"branch switched" / "kept the branch" while it is true: set by a drag frame that jumped,
    cleared by the next edit that moves the arm some other way (undo, a pose set, a new drag...)."""
    formulas: tuple[str, ...] = ()
    """ids (:data:`app.features.formulas.FORMULA_IDS`) the formula panel shows; () = the model's usual ones."""
    timeline: Any = None
    """the timeline's target trajectory and its solved poses (:mod:`app.features.timeline`), None when off."""
    section_method: str = "newton"
    """the c-space section's direction θ*: "newton" (J⁻¹Δp) or "transpose" (Jᵀe)."""
    lesson: Any = None
    """the open lesson and its step (lesson mode), None when no lesson is open."""
    open_asked: Any = None
    """the :class:`app.base.actions.LoadPreset` / ``OpenSceneFile`` waiting on the unsaved-edits
    question (None when not asking)."""

    def snapshot(self) -> Snapshot:
        """The undoable part of the state, copied."""
        return Snapshot(
            self.q.copy(),
            tuple(self.goals),
            self.solver,
            dict(self.solver_params),
            self.model,
            self.locked,
            self.rest_weight,
        )

    def record_undo(self) -> None:
        """Before an undoable edit: push the undoable part of the state (at most
        :data:`UNDO_LIMIT` entries), drop the redo stack, mark the document edited."""
        self.revision += 1
        self.undo_stack.append(self.snapshot())
        del self.undo_stack[:-UNDO_LIMIT]
        self.redo_stack.clear()
        self.dirty = True

    def target_position(self, goal: int) -> Array:
        """World position (3,) of a goal's target (pose goals: their translation)."""
        g = self.goals[goal]
        t = np.asarray(g.target)
        if g.kind is GoalKind.POSE:
            return t[:3, 3].copy()
        return t.copy()

    def draggable_goals(self) -> list[int]:
        """Indices of goals whose target has a position the mouse can drag."""
        return [
            i for i, g in enumerate(self.goals) if g.kind in (GoalKind.POSITION, GoalKind.POSE, GoalKind.COM)
        ]
