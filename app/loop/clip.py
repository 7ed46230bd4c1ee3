"""File › Export clip: a GIF of the last motion — a drag, a step-mode playback, a race playback.

While the app runs, :class:`ClipRecorder` keeps what each frame showed (the pose, the goals,
the solve, the race and its playback step, the model) for the
frames of the current *motion*: frames where something moved, until nothing did for
``STILL_S`` seconds; the next motion starts a new clip. Export renders those frames again,
offscreen, at the clip's size through the app's own frame function (:func:`app.loop.export.render_figure`)
and writes them with :class:`app.loop.gif.GifWriter` (one palette, delta frames, frame times from
the recording, a first frame that does not stall). It runs a few frames per window frame
(:meth:`ClipExport.step`), so the window stays responsive and shows the progress.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.base.state import AppState
from app.loop.export import Figure, render_figure
from app.loop.gif import GifWriter

STILL_S = 1.0
"""seconds without motion that end a clip."""
MAX_FRAMES = 1800
"""a clip keeps at most this many frames (30 s at 60 Hz); older ones are dropped."""
SIZES: tuple[tuple[str, tuple[int, int]], ...] = (
    ("640 x 400", (640, 400)),
    ("960 x 540", (960, 540)),
    ("1280 x 720", (1280, 720)),
)
"""the clip sizes the export popup offers."""


@dataclass(frozen=True)
class ClipFrame:
    """What one frame showed (the fields drawing reads), and how long after the previous one."""

    dt: float
    fields: dict[str, Any]


_DRAWN = (
    "model",
    "goals",
    "q",
    "result",
    "race",
    "race_step",
    "stepper",
    "solver",
    "use_limits",
    "selected_goal",
)
"""the AppState fields a frame of a clip shows (the rest is the export's current state). Not the
camera: the clip has one steady view, framed for its size (orbiting alone is no motion)."""


_SKIPPED = np.zeros((1, 1, 3), np.uint8)
"""stands for a frame the GIF does not keep (its time still counts)."""


def _shown(state: AppState) -> dict[str, Any]:
    out = {name: getattr(state, name) for name in _DRAWN}
    out["q"] = np.array(state.q, copy=True)
    return out


def _moved(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether a frame shows something else than the previous one: the pose by value, plain
    values (race step, solver name...) by equality, everything else (models, goal tuples, solve
    results, race dicts: replaced, never changed in place) by identity."""
    for name in _DRAWN:
        x, y = a[name], b[name]
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not (np.shape(x) == np.shape(y) and np.array_equal(x, y)):
                return True
        elif isinstance(x, (int, float, str, bool, type(None))):
            if x != y:
                return True
        elif x is not y:
            return True
    return False


@dataclass
class ClipRecorder:
    """The frames of the last motion (see the module docstring)."""

    frames: list[ClipFrame] = field(default_factory=list)
    still: float = 0.0
    _last: dict[str, Any] | None = None

    def record(self, state: AppState, dt: float) -> None:
        """Called once per frame after the update step."""
        now = _shown(state)
        if self._last is None:
            self._last = now
            return
        if _moved(self._last, now):
            if self.still >= STILL_S:  # a new motion: the previous clip ends
                self.frames = [ClipFrame(0.0, self._last)]
            elif not self.frames:
                self.frames = [ClipFrame(0.0, self._last)]
            self.frames.append(ClipFrame(dt, now))
            if len(self.frames) > MAX_FRAMES:
                del self.frames[0]
            self.still = 0.0
        else:
            self.still += dt
        self._last = now

    @property
    def seconds(self) -> float:
        """Length of the recorded clip."""
        return float(sum(f.dt for f in self.frames))


@dataclass
class ClipExport:
    """Renders a recorded clip into a GIF, a few frames at a time."""

    app: Any
    """the :class:`~app.playground.Playground` whose frame function draws the clip."""
    frames: list[ClipFrame]
    path: Path
    size: tuple[int, int] = (640, 400)
    panels: bool = False
    every: int = 2
    """keep every n-th frame (2: 30 fps from 60 Hz frames)."""
    done: int = 0
    writer: GifWriter = field(init=False)
    camera: Any = None
    """the clip's camera: the first frame's view direction, framed once for the clip's size
    (one steady view for the whole clip; see :mod:`app.view.framing`)."""

    def __post_init__(self) -> None:
        if not self.frames:
            raise ValueError("no motion recorded yet: drag a target, step or play a race first")
        self.writer = GifWriter(every=self.every)

    def _frame_camera(self, state: AppState, scale: float) -> Any:
        from app.view import framing

        keep = state.ui.panels
        state.ui.panels = self.panels
        try:
            rect = self.app._view_rect(self.size[0], self.size[1], scale)
        finally:
            state.ui.panels = keep
        return framing.frame_camera(state, self.size, rect, scale)

    @property
    def finished(self) -> bool:
        return self.done >= len(self.frames)

    def step(self, runner: Any, window: tuple[int, int], count: int = 8) -> Path | None:
        """Render up to ``count`` more frames; returns the GIF's path once it is written."""
        state = self.app.state
        keep = {name: getattr(state, name) for name in (*_DRAWN, "camera")}
        try:
            while not self.finished and count > 0:
                frame = self.frames[self.done]
                for name, value in frame.fields.items():
                    setattr(state, name, copy.copy(value) if isinstance(value, np.ndarray) else value)
                if self.camera is None:
                    self.camera = self._frame_camera(state, runner.ui_scale)
                state.camera = self.camera
                px = _SKIPPED
                if self.done % self.every == 0:  # the frames the GIF keeps (the others add time)
                    px = render_figure(
                        runner, self.app, window, Figure(str(self.path), self.size, panels=self.panels)
                    )
                self.writer.add(px, frame.dt, self.done)
                self.done += 1
                count -= 1
        finally:
            for name, value in keep.items():
                setattr(state, name, value)
        if self.finished:
            return self.writer.save(self.path)
        return None
