"""``ikplay replay SESSION``: play a recorded session back headless (EGL, no display needed).

::

    ikplay replay drag.session --out frames/ --frames 0,10,last --gif drag.gif --log log.csv
    ikplay replay drag.session --frames all --out seq/        # a PNG sequence
    ikplay replay drag.session --solver my_solver.py          # a session that used your solver

Writes PNGs of the chosen frames (``frame_00010.png``; ``all`` = every frame, ``last`` = the
final one), an animated GIF (Pillow) and a solver log: per frame the solver, status,
iterations, position / orientation error and q (CSV, or JSON when the name ends in ``.json``).
At the end the final q is compared with the one recorded: a mismatch exits with status 3.

Exit status: 0 done (and the end state matches), 1 a bad session / scene / option (the message
says what and where; no traceback), 3 the replay's end state differs from the recording.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.loop.gif import GifWriter
from app.loop.session import Session, load_session, seed_everything

#: end-state check: max |q_replay - q_recorded| accepted (exact replays give 0)
END_STATE_TOLERANCE = 1e-9


@dataclass
class ReplayResult:
    """What a replay produced."""

    frames: int
    images: dict[int, np.ndarray] = field(default_factory=dict)
    """frame index -> (H, W, 3) uint8 of the frames asked for."""
    written: list[Path] = field(default_factory=list)
    log: list[dict[str, Any]] = field(default_factory=list)
    end_q: np.ndarray | None = None
    recorded_q: np.ndarray | None = None

    @property
    def end_error(self) -> float | None:
        """max |Δq| between the replay's end state and the recorded one (None if not recorded)."""
        if self.end_q is None or self.recorded_q is None or self.end_q.shape != self.recorded_q.shape:
            return None
        return float(np.max(np.abs(self.end_q - self.recorded_q), initial=0.0))


def parse_frames(text: str, n: int) -> list[int]:
    """``"0,10,last"`` / ``"all"`` / ``"none"`` → sorted frame indices in ``[0, n)``.

    Negative numbers count from the end (``-1`` = last). Raises ValueError naming a bad entry.
    """
    text = text.strip().lower()
    if text in ("", "none"):
        return []
    if text == "all":
        return list(range(n))
    out: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        if part == "last":
            k = n - 1
        elif part == "first":
            k = 0
        else:
            try:
                k = int(part)
            except ValueError:
                raise ValueError(
                    f"--frames: {part!r} is not a frame number, 'first', 'last' or 'all'"
                ) from None
            if k < 0:
                k += n
        if not 0 <= k < n:
            raise ValueError(f"--frames: frame {part} out of range; the session has {n} frames (0..{n - 1})")
        out.add(k)
    return sorted(out)


def _log_row(i: int, t: float, state: Any) -> dict[str, Any]:
    r = state.result
    row: dict[str, Any] = {
        "frame": i,
        "time": round(t, 9),
        "solver": state.solver,
        "status": r.status.value if r is not None else "",
        "iterations": r.iterations if r is not None else 0,
        "position_error": float(r.position_error) if r is not None else float("nan"),
        "orientation_error": float(r.orientation_error) if r is not None else float("nan"),
    }
    for k, v in enumerate(state.q):
        row[f"q{k}"] = float(v)
    return row


def replay(
    session: Session,
    *,
    keep: Sequence[int] = (),
    on_frame: Callable[[int, np.ndarray], None] | None = None,
    every_frame_pixels: bool = False,
    msaa: int = 2,
) -> ReplayResult:
    """Replay ``session`` headless and return the kept frames, the log and the end state.

    Args:
        keep: frame indices whose pixels go into ``result.images``.
        on_frame: called with (index, pixels) for every frame when ``every_frame_pixels``
            (e.g. to build a GIF), else only for the kept frames.
        msaa: scene MSAA samples of the headless host (the recording's window used 2).

    Raises :class:`~app.loop.session.SessionError` subclasses for a scene that cannot be rebuilt, and
    ``HostError`` when EGL is missing.
    """
    from app.hosts.headless import HeadlessHost
    from app.playground import Playground

    seed_everything(session.seed)
    state = session.build_state()
    app = Playground(state)
    keep_set = set(keep)
    res = ReplayResult(frames=len(session.frames), recorded_q=session.end_q)
    w, h = session.size
    t = 0.0
    with HeadlessHost(w, h, msaa=msaa) as host:
        for i, fr in enumerate(session.frames):
            if fr.size != host.size:
                host.resize(*fr.size)
            if fr.actions:
                app.dispatch(*fr.actions)
            host.frame(list(fr.events), fr.dt, app.build)
            t += fr.dt
            res.log.append(_log_row(i, t, app.state))
            if i in keep_set or every_frame_pixels:
                px = host.read_pixels(3)
                if i in keep_set:
                    res.images[i] = px
                if on_frame is not None:
                    on_frame(i, px)
    res.end_q = np.array(app.state.q, dtype=float)
    return res


def write_log(rows: list[dict[str, Any]], path: Path) -> Path:
    """The solver log as CSV (default) or JSON (``.json``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".json":
        clean = [
            {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in r.items()}
            for r in rows
        ]
        path.write_text(json.dumps(clean, indent=1) + "\n", encoding="utf-8")
        return path
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with path.open("w", newline="", encoding="utf-8") as fh:
        wr = csv.DictWriter(fh, fieldnames=keys)
        wr.writeheader()
        for r in rows:
            wr.writerow({k: repr(v) if isinstance(v, float) else v for k, v in r.items()})
    return path


def check_user_solvers(session: Session, given: Sequence[str]) -> None:
    """Load the user solver files ``given`` (``--solver``) that the session starts with, and make
    sure every file the session loads (``LoadUserSolver`` actions) was given: a session file
    never makes ikplay run code by itself. Raises ``IkError`` naming the missing files."""
    from app.base import actions as A
    from app.features import user_solver
    from ikcore import IkError

    allowed = {str(Path(p).expanduser().resolve()) for p in given}
    in_actions = [
        str(Path(a.path).expanduser().resolve())
        for fr in session.frames
        for a in fr.actions
        if isinstance(a, A.LoadUserSolver)
    ]
    needed = list(dict.fromkeys([*session.user_solvers, *in_actions]))
    missing = [p for p in needed if p not in allowed]
    if missing:
        raise IkError(
            f"this session runs your solver file(s) {', '.join(missing)}; pass --solver FILE for each "
            "to replay it (user code is only loaded when you ask for it)"
        )
    for p in given:
        if str(Path(p).expanduser().resolve()) not in in_actions:
            user_solver.load_solver_file(p)


def main(argv: list[str]) -> int:
    """Command-line entry (see the module docstring)."""
    ap = argparse.ArgumentParser(
        prog="ikplay replay", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("session", help="a session file recorded with `ikplay --record FILE`")
    ap.add_argument("--out", default=None, help="folder for the frame PNGs (default: SESSION-replay/)")
    ap.add_argument("--frames", default="last", help="frames to save: 0,10,last | all | none (default: last)")
    ap.add_argument("--gif", default=None, help="write an animated GIF of the replay")
    ap.add_argument("--gif-every", type=int, default=1, help="keep every N-th frame in the GIF")
    ap.add_argument("--gif-scale", type=float, default=1.0, help="scale the GIF frames (e.g. 0.5)")
    ap.add_argument("--log", default=None, help="solver log per frame: log.csv or log.json")
    ap.add_argument(
        "--solver", metavar="FILE", action="append", default=[], help="load your solver file first"
    )
    ap.add_argument(
        "--use-solver",
        metavar="KEY",
        default=None,
        help="start with this solver instead of the recorded one (e.g. yours: compare the logs)",
    )
    ap.add_argument("--partial", action="store_true", help="replay a truncated session's complete frames")
    ap.add_argument("--no-check", action="store_true", help="do not compare the end state with the recording")
    args = ap.parse_args(argv)

    from app.hosts.errors import HostError
    from ikcore import IkError

    gif: GifWriter | None = None
    try:
        session = load_session(args.session, allow_truncated=args.partial)
        keep = parse_frames(args.frames, len(session.frames))
        if args.gif_every < 1 or not (0.05 <= args.gif_scale <= 4):
            raise ValueError("--gif-every must be >= 1 and --gif-scale in [0.05, 4]")
        check_user_solvers(session, args.solver)
        if args.use_solver:
            session = session.with_solver(args.use_solver)
        gif = GifWriter(args.gif_every, args.gif_scale) if args.gif else None
        dts = [fr.dt for fr in session.frames]

        def add(i: int, px: np.ndarray) -> None:
            if gif is not None:
                gif.add(px, dts[i], i)

        result = replay(session, keep=keep, on_frame=add, every_frame_pixels=gif is not None)
        out = Path(args.out) if args.out else Path(f"{Path(args.session).with_suffix('')}-replay")
        if result.images:
            from PIL import Image

            out.mkdir(parents=True, exist_ok=True)
            for i, px in sorted(result.images.items()):
                p = out / f"frame_{i:05d}.png"
                Image.fromarray(px).save(p)
                result.written.append(p)
        if gif is not None:
            result.written.append(gif.save(Path(args.gif)))
        if args.log:
            result.written.append(write_log(result.log, Path(args.log)))
    except (IkError, HostError, ValueError, OSError) as exc:
        print(f"ikplay replay: {exc}", file=sys.stderr)
        return 1
    finally:
        from app.features import user_solver

        user_solver.unload_all()
    for p in result.written:
        print(f"wrote {p}")
    last = result.log[-1] if result.log else None
    if last is not None:
        print(
            f"replayed {result.frames} frames; end: solver {last['solver']}, status {last['status'] or '-'}, "
            f"position error {last['position_error']:.3g} m"
        )
    err = result.end_error
    if err is not None and not args.no_check:
        if err > END_STATE_TOLERANCE:
            print(
                f"ikplay replay: the end state differs from the recording (max |Δq| = {err:.3g}); "
                "the solver, the scene or the build changed since it was recorded",
                file=sys.stderr,
            )
            return 3
        print(f"end state matches the recording (max |Δq| = {err:.3g})")
    return 0
