"""Recorded sessions: the file format, its reader, and the :class:`Recorder`.

A session is what it takes to replay an interaction exactly, headless: the scene (its full
content, so a later edit of a preset file does not change the replay), the camera, the UI
toggles, the solver and its parameters, an RNG seed, the window size, and per frame the input
events the frame applied and its ``dt``. ``ikplay replay SESSION`` (:mod:`app.cli.replay`) plays it
back; the same session gives the same frames.

File format (version 1): JSON lines, UTF-8, one object per line.

* line 1, the header::

    {"format": "ikplay-session", "version": 1, "ikplay": "0.1.0",
     "scene": {...scene file content (ikcore.io.scene_to_dict)...},
     "scene_base": "/abs/folder/for/relative/urdf/paths" | null,
     "model_sha256": "...", "camera": {...radians, with home...}, "ui": {...UiToggles...},
     "solver": "dls", "solver_params": {...}, "user_solvers": ["/abs/my_solver.py"],
     "seed": 0, "size": [1280, 720]}

* one line per frame: ``{"i": 0, "dt": 0.016667, "ev": [events_to_list(...)]}`` plus
  ``"size": [w, h]`` when the framebuffer size changed;
* the last line, written when recording stops: ``{"end": true, "frames": N, "q": [...],
  "solver": "dls", "status": "converged"}`` — the end state a replay is checked against.

A file without the end line (the app was killed mid-recording) is reported as truncated; read it
with ``allow_truncated=True`` (``ikplay replay --partial``) to replay the complete frames.

Exactness: the frame code never reads a clock, and :class:`~app.loop.frame_runner.FrameRunner`
reports in ``FrameInput.events`` exactly the events it applied in each frame (after its input
trickling), so replaying those per frame reproduces every frame. Floats are written with
Python's shortest round-trip repr. Not captured: edits of a user's solver file during the
recording (reloads), and time budgets of user solvers (a wall-clock limit).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import os
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from app.base.camera import OrbitCamera
from app.base.events import Event, EventError, events_from_list, events_to_list
from ikcore.errors import FileFormatError, IkError

if TYPE_CHECKING:
    from app.base.state import AppState
    from app.loop.frame_runner import BuildFn, FrameInput, FrameOutput

__all__ = [
    "SESSION_FORMAT",
    "SESSION_VERSION",
    "Recorder",
    "Session",
    "SessionError",
    "SessionFrame",
    "SessionSceneError",
    "SessionTruncatedError",
    "SessionVersionError",
    "load_session",
    "model_fingerprint",
    "session_header",
]

SESSION_FORMAT = "ikplay-session"
SESSION_VERSION = 1
MAX_SESSION_BYTES = 64 * 1024 * 1024


class SessionError(FileFormatError):
    """A session file cannot be replayed; the message names the file, the line and the fix."""


class SessionVersionError(SessionError):
    """The session was written in another format version than this build reads."""


class SessionTruncatedError(SessionError):
    """The session file ends early (no end line, or a cut-off last line)."""


class SessionSceneError(SessionError):
    """The session's scene cannot be rebuilt as recorded (bad scene, a changed model, a user
    solver that was not given)."""


@dataclass(frozen=True)
class SessionFrame:
    """One recorded frame: the events applied in it, its ``dt``, the framebuffer size and the
    actions code queued before it."""

    events: tuple[Event, ...]
    dt: float
    size: tuple[int, int]
    actions: tuple[Any, ...] = ()


@dataclass(frozen=True)
class Session:
    """A parsed session file (see the module docstring for the fields)."""

    header: dict[str, Any]
    frames: tuple[SessionFrame, ...]
    end: dict[str, Any] | None = None
    """the end line (None for a truncated file read with ``allow_truncated``)."""
    path: Path | None = None

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) at the start."""
        w, h = self.header["size"]
        return int(w), int(h)

    @property
    def seed(self) -> int:
        """The RNG seed the replay starts from."""
        return int(self.header.get("seed", 0))

    @property
    def user_solvers(self) -> list[str]:
        """Paths of user solver files the recording had loaded."""
        return [str(p) for p in self.header.get("user_solvers", [])]

    @property
    def end_q(self) -> np.ndarray | None:
        """The recorded final configuration (None if not recorded)."""
        if self.end is None or "q" not in self.end:
            return None
        return np.asarray(self.end["q"], dtype=float)

    def with_solver(self, key: str) -> Session:
        """The same session starting with another solver (its default parameters)."""
        header = {**self.header, "solver": key, "solver_params": {}}
        return dataclasses.replace(self, header=header, end=None)

    def build_state(self) -> AppState:
        """A fresh :class:`~app.base.state.AppState` as it was when the recording started.

        The scene is rebuilt from the stored content; the model must hash to the recorded
        ``model_sha256`` (else :class:`SessionSceneError`: the model definition changed since).
        Solvers named by the session must be registered (load user solver files first).
        """
        from app.base import solving
        from app.features.scenes import state_from_scene
        from ikcore.io import scene_from_dict

        h = self.header
        where = f"{self.path or 'session'}: line 1"
        base = h.get("scene_base")
        try:
            scene = scene_from_dict(h["scene"], location=f"{where} $.scene", base_dir=base, source=None)
        except IkError as exc:
            raise SessionSceneError(f"the recorded scene cannot be loaded: {exc}", where) from None
        want = h.get("model_sha256")
        if want and model_fingerprint(scene.model) != want:
            raise SessionSceneError(
                f"the model of scene {h['scene'].get('name', '?')!r} has changed since this session was "
                "recorded, so the replay would not be exact; record the session again",
                where,
            )
        solver = str(h.get("solver", scene.solver))
        if solver not in solving.solver_names():
            hint = (
                f" (it came from {', '.join(self.user_solvers)}: pass --solver FILE to load it)"
                if self.user_solvers
                else ""
            )
            raise SessionSceneError(f"the session's solver {solver!r} is not available{hint}", where)
        state = state_from_scene(scene, h["scene"].get("name"))
        state.solver = solver
        params = solving.default_params(solving.solver_info(solver))
        params.update({k: v for k, v in dict(h.get("solver_params", {})).items() if k in params})
        state.solver_params = params
        for k, v in dict(h.get("ui", {})).items():
            if hasattr(state.ui, k):
                setattr(state.ui, k, v)
        if h.get("camera"):
            state.camera = camera_from_json(h["camera"])
        return state


# ----------------------------------------------------------------------------------------- helpers


def model_fingerprint(model: Any) -> str:
    """sha256 of the model's canonical JSON form (detects a changed preset or URDF)."""
    from ikcore.io import model_to_dict

    text = json.dumps(model_to_dict(model), sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def camera_to_json(cam: OrbitCamera) -> dict[str, Any]:
    """The camera's exact parameters (radians) and its home, as JSON."""
    d = {f.name: getattr(cam, f.name) for f in dataclasses.fields(cam) if f.name != "home"}
    d["target"] = list(cam.target)
    d["home"] = [list(v) if isinstance(v, tuple) else v for v in (cam.home or ())]
    return d


def camera_from_json(d: dict[str, Any]) -> OrbitCamera:
    """Inverse of :func:`camera_to_json`."""
    kw = {k: v for k, v in d.items() if k != "home"}
    kw["target"] = tuple(float(v) for v in kw.get("target", (0.0, 0.0, 0.0)))
    home = d.get("home")
    if home:
        home = tuple(tuple(v) if isinstance(v, list) else v for v in home)
        kw["home"] = home
    return OrbitCamera(**kw)


def session_header(
    state: AppState, *, size: tuple[int, int], seed: int = 0, user_solvers: Sequence[str] = ()
) -> dict[str, Any]:
    """The header line for a recording that starts from ``state``."""
    from app.features.scenes import scene_from_state
    from ikcore import __version__
    from ikcore.io import scene_to_dict

    scene = scene_from_state(state)
    base = None
    if state.scene is not None and state.scene.source is not None:
        base = str(Path(state.scene.source).resolve().parent)
    return {
        "format": SESSION_FORMAT,
        "version": SESSION_VERSION,
        "ikplay": __version__,
        "scene": scene_to_dict(scene),
        "scene_base": base,
        "model_sha256": model_fingerprint(state.model),
        "camera": camera_to_json(state.camera),
        "ui": dataclasses.asdict(state.ui),
        "solver": state.solver,
        "solver_params": dict(state.solver_params),
        "user_solvers": [str(Path(p).resolve()) for p in user_solvers],
        "seed": int(seed),
        "size": [int(size[0]), int(size[1])],
    }


def _dumps(obj: Any) -> str:
    try:
        return json.dumps(obj, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    except ValueError:  # NaN somewhere (e.g. a solver param): keep the file valid JSON
        return json.dumps(_denan(obj), ensure_ascii=False, separators=(",", ":"))


def _denan(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _denan(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_denan(v) for v in obj]
    return obj


def action_to_dict(action: Any) -> dict[str, Any]:
    """JSON form of an :mod:`app.base.actions` dataclass: ``{"type": "SetTarget", ...fields}``."""
    d = {"type": type(action).__name__}
    for f in dataclasses.fields(action):
        v = getattr(action, f.name)
        d[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
    return json.loads(_dumps(d))


def action_from_dict(d: dict[str, Any]) -> Any:
    """Inverse of :func:`action_to_dict` (lists stay lists; the update step accepts them)."""
    from app.base import actions as A

    cls = getattr(A, str(d.get("type")), None)
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise ValueError(f"unknown action type {d.get('type')!r}")
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k != "type"}
    return cls(**kw)


def seed_everything(seed: int) -> None:
    """Seed Python's and numpy's global generators (solvers use their own seeded ones)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)


# ------------------------------------------------------------------------------------------ reading


def load_session(path: str | os.PathLike[str], *, allow_truncated: bool = False) -> Session:
    """Read and validate a session file.

    Raises :class:`SessionVersionError` (another format version), :class:`SessionTruncatedError`
    (no end line; unless ``allow_truncated``) or :class:`SessionError` (not a session, bad JSON,
    a malformed event), each naming the file and line.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_SESSION_BYTES:
            raise SessionError(
                f"file is {size} bytes, more than the {MAX_SESSION_BYTES} a session may have", str(p)
            )
        raw = p.read_bytes()
    except FileNotFoundError:
        raise SessionError("session file not found", str(p)) from None
    except IsADirectoryError:
        raise SessionError("is a folder, not a session file", str(p)) from None
    except OSError as exc:
        raise SessionError(f"cannot read: {exc.strerror or exc}", str(p)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SessionError(f"not UTF-8 text (byte {exc.start}): not a session file", str(p)) from None
    return parse_session(text, location=str(p), allow_truncated=allow_truncated, path=p)


def parse_session(
    text: str, *, location: str = "session", allow_truncated: bool = False, path: Path | None = None
) -> Session:
    """Parse a session from its text (see :func:`load_session`)."""
    lines = text.split("\n")
    ends_with_newline = text.endswith("\n")
    if ends_with_newline:
        lines = lines[:-1]
    if not lines or not lines[0].strip():
        raise SessionError("empty file: not an ikplay session", location)

    if allow_truncated and not ends_with_newline and len(lines) > 1:
        try:
            json.loads(lines[-1])
        except json.JSONDecodeError:
            lines = lines[:-1]  # a line cut off mid-write: keep the complete ones

    def parse(i: int) -> Any:
        try:
            return json.loads(lines[i])
        except json.JSONDecodeError as exc:
            last = i == len(lines) - 1
            if last and not ends_with_newline and lines[i].lstrip().startswith("{"):
                raise SessionTruncatedError(
                    f"line {i + 1} is cut off ({exc.msg}); the recording stopped mid-write. "
                    "Pass --partial to replay the complete frames",
                    location,
                ) from None
            raise SessionError(
                f"line {i + 1}: not JSON ({exc.msg} at column {exc.colno})", location
            ) from None

    header = parse(0)
    if not isinstance(header, dict) or header.get("format") != SESSION_FORMAT:
        raise SessionError(f'line 1: not an ikplay session (no "format": "{SESSION_FORMAT}")', location)
    version = header.get("version")
    if version != SESSION_VERSION:
        raise SessionVersionError(
            f"session format version {version!r}, but this ikplay ({header.get('ikplay', '?')} wrote it) "
            f"reads version {SESSION_VERSION}; record it again with this version",
            location,
        )
    for key, kind in (("scene", dict), ("size", list)):
        if not isinstance(header.get(key), kind):
            raise SessionError(f"line 1: header field {key!r} is missing or not a {kind.__name__}", location)
    try:
        w, h = (int(v) for v in header["size"])
    except (TypeError, ValueError):
        raise SessionError(
            f"line 1: size must be [width, height], got {header['size']!r}", location
        ) from None
    if not (0 < w <= 16384 and 0 < h <= 16384):
        raise SessionError(f"line 1: size {w}x{h} out of range", location)
    size = (w, h)
    frames: list[SessionFrame] = []
    end: dict[str, Any] | None = None
    for i in range(1, len(lines)):
        if not lines[i].strip():
            continue
        obj = parse(i)
        if end is not None:
            raise SessionError(f"line {i + 1}: data after the end line", location)
        if not isinstance(obj, dict):
            raise SessionError(f"line {i + 1}: expected a JSON object", location)
        if obj.get("end"):
            end = obj
            continue
        try:
            if "size" in obj:
                sw, sh = (int(v) for v in obj["size"])
                size = (sw, sh)
            dt = float(obj["dt"])
            if not (math.isfinite(dt) and dt > 0):
                raise ValueError(f"dt must be a positive number, got {obj['dt']!r}")
            events = tuple(events_from_list(list(obj.get("ev", []))))
            acts = tuple(action_from_dict(a) for a in obj.get("act", []))
        except (KeyError, TypeError, ValueError, EventError) as exc:
            raise SessionError(f"line {i + 1}: bad frame ({exc})", location) from None
        if int(obj.get("i", len(frames))) != len(frames):
            raise SessionError(
                f"line {i + 1}: frame number {obj.get('i')!r}, expected {len(frames)} (lines lost?)", location
            )
        frames.append(SessionFrame(events, dt, size, acts))
    if end is None and not allow_truncated:
        raise SessionTruncatedError(
            f"no end line after {len(frames)} frames: the recording did not finish (the app quit "
            "without closing it?). Pass --partial to replay the complete frames",
            location,
        )
    if end is not None and int(end.get("frames", len(frames))) != len(frames):
        raise SessionTruncatedError(
            f"the end line says {end.get('frames')} frames but the file has {len(frames)}", location
        )
    return Session(header=header, frames=tuple(frames), end=end, path=path)


# ---------------------------------------------------------------------------------------- recording


class Recorder:
    """Records a session while a host runs, without changing the frame code.

    Start it on the fresh state, before the app's first solve, then wrap the build callback
    (any host)::

        state = open_scene("two_link")
        rec = Recorder("drag.session", state, size=(1280, 720))
        app = Playground(state)      # solves the scene's goals, as the replay will
        host.run(rec.wrap(app.build, app))
        rec.close()

    or call :meth:`record` with each :class:`~app.loop.frame_runner.FrameInput` from your own loop.
    Each frame is written (and flushed) as it happens, so a crash leaves the frames so far
    (readable with ``allow_truncated``); :meth:`close` writes the end line.

    The replay rebuilds the state from the header and creates a fresh ``Playground`` from it, so
    the recording must start from a state the ``Playground`` has not solved yet (``result is
    None``) for the replay's frames to equal the recorded ones; starting from an app that has
    already run still replays exactly (replay = replay) but its first solve may differ.

    Args:
        path: the session file to write (replaced).
        source: an :class:`~app.base.state.AppState`, or the app (anything with ``.state``); the
            recording starts from its current state.
        size: framebuffer size at the start.
        seed: RNG seed, applied now (:func:`seed_everything`) and again by the replay.
        user_solvers: user solver files loaded in this session (a replay needs them).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        source: Any,
        *,
        size: tuple[int, int],
        seed: int = 0,
        user_solvers: Sequence[str] = (),
    ) -> None:
        self.path = Path(path)
        self._source = source
        self.frames = 0
        self._size = (int(size[0]), int(size[1]))
        self._closed = False
        if user_solvers == () and self._state() is not None:
            from app.features import user_solver

            user_solvers = [str(f.path) for f in user_solver.loaded_files()]
        header = session_header(self._state(), size=self._size, seed=seed, user_solvers=user_solvers)
        seed_everything(seed)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh: TextIO = self.path.open("w", encoding="utf-8", newline="\n")
        self._write(header)

    def _state(self) -> AppState:
        return getattr(self._source, "state", self._source)

    def _write(self, obj: Any) -> None:
        self._fh.write(_dumps(obj) + "\n")
        self._fh.flush()

    def record(self, frame: FrameInput, actions: Sequence[Any] = ()) -> None:
        """Append one frame: its applied events, dt, size and the actions code queued for it
        (``app.dispatch``: a window-close request, a loaded file...)."""
        if self._closed:
            return
        line: dict[str, Any] = {
            "i": self.frames,
            "dt": float(frame.dt),
            "ev": events_to_list(list(frame.events)),
        }
        if actions:
            line["act"] = [action_to_dict(a) for a in actions]
        size = (int(frame.width), int(frame.height))
        if size != self._size:
            line["size"] = list(size)
            self._size = size
        self._write(line)
        self.frames += 1

    def attach(self, app: Any) -> None:
        """Follow ``app`` (its ``.state`` for the end line, its ``.pending`` actions per frame)."""
        self._source = app

    def wrap(self, build: BuildFn, app: Any = None) -> Callable[[FrameInput], FrameOutput]:
        """A build callback that records each frame (and the actions ``app`` has queued for it,
        e.g. a loaded solver file or a window-close request), then calls ``build``."""
        if app is not None:
            self.attach(app)
        elif hasattr(getattr(build, "__self__", None), "pending"):
            self.attach(build.__self__)  # type: ignore[attr-defined]

        def recorded(frame: FrameInput) -> FrameOutput:
            self.record(frame, list(getattr(self._source, "pending", ())))
            return build(frame)

        return recorded

    def close(self) -> None:
        """Write the end line (final q, solver, status) and close the file. Idempotent."""
        if self._closed:
            return
        state = self._state()
        end: dict[str, Any] = {"end": True, "frames": self.frames}
        if state is not None:
            end["q"] = [float(v) for v in state.q]
            end["solver"] = state.solver
            end["status"] = state.result.status.value if state.result is not None else None
        with contextlib.suppress(OSError, ValueError):
            self._write(end)
        self._closed = True
        self._fh.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
