"""Lesson mode: a lecture as a data file of steps, each setting the app up exactly.

A lesson file (``assets/lessons/NAME.json``, UTF-8 JSON, **format "ikplay-lesson", version 1**)::

    {
      "format": "ikplay-lesson", "version": 1,
      "title": "Forward and inverse kinematics",
      "description": "one line",                    # optional
      "steps": [STEP, ...]                            # at least one
    }

A ``STEP`` (only ``id`` and ``title`` are required; the first step needs ``scene``)::

    {
      "id": "two-link-fk",                            # unique, lower-case letters, digits, - and _
      "title": "The 2-segment arm",
      "text": ["a paragraph", "• a bullet", ...],     # or one string, paragraphs split by blank lines
      "concepts": ["two-link-fk"],                    # ids of CONCEPT_IDS (the lecture's list)
      "formulas": ["two_link_fk"],                    # ids of app.features.formulas.FORMULA_IDS
      "scene": "two_link",                            # a preset, or a scene file relative to the
                                                      # lesson; omitted: the previous step's scene
      "solver": "dls" | {"name": "dls", "params": {...}},
      "goals": [0],                                   # keep only these of the scene's goals
      "targets": [[x, y, z] | null, ...],             # goal k's target position (m); null keeps it
      "q": [θ₁, θ₂, ...],                             # the start pose (rad / m); default: the scene's
      "solve": true,                                  # false: show the pose as it is (FK slides)
      "use_limits": true, "rest_weight": 0.0,
      "camera": {"view": "2d", "azimuth": -60, ...},  # a view of ikplay render --view and/or the
                                                      # scene file's camera keys (degrees)
      "view": {"show_angles": true, ...},             # UiToggles by name (see STEP_TOGGLES)
      "tab": "Jacobian",                              # the analysis window's tab brought to front
      "motion": MOTION                                # optional, runs when the step opens
    }

``MOTION`` runs over the frames after the step opens, driven by the frame's ``dt`` (never a
clock), and ends exactly at its last point:

* ``{"kind": "drag", "goal": 0, "path": [[x, y, z], ...], "duration": 3.0}`` — goal 0's target
  moves along the polyline (equal time per segment), solved each frame as a drag is;
* ``{"kind": "sweep", "joint": 0 | "joint1", "from": a, "to": b, "duration": 2.0}`` — one q entry
  moves from a (default: its value when the step opens) to b without solving (FK);
* ``{"kind": "iterate", "count": 8, "duration": 4.0}`` — step mode: one solver iteration every
  duration / count seconds (needs ``"view": {"step_mode": true}``);
* ``{"kind": "timeline", "path": [[x, y, z], ...], "duration": 4.0, "fit": "track" | "spline",
  "goal": 0}`` — the timeline (:mod:`app.features.timeline`) takes the target path and plays it.

Validation collects every problem with its place (``lesson.json: $.steps[3](two-link-fk).q``)
and raises one :class:`~ikcore.io.FileProblemsError`, with the helpers the scene loader
uses (:class:`~ikcore.io.Problems`); a step's scene is opened by the scene loader, so
its problems are reported too. ``ikplay check LESSON.json`` reports them (see
:mod:`app.cli.lesson`).

Applying a step is :mod:`app.features.lesson` (which re-exports everything here).
"""

from __future__ import annotations

import copy
import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.base.camera import VIEWS
from app.features.formulas import FORMULA_IDS
from ikcore.errors import FileFormatError, IkError
from ikcore.io import (
    Problems,
    check_camera,
    opening,
    parse_json,
    problems_of,
    read_text,
    scene_fields,
    tree_problem,
)
from ikcore.io import scene as scene_io
from ikcore.model import MAX_LENGTH, MAX_REACH
from ikcore.problem import GoalKind
from ikcore.resources import shipped_dir

__all__ = [
    "CONCEPTS",
    "CONCEPT_IDS",
    "DEFAULT_LESSON",
    "LESSONS_DIR",
    "LESSON_FORMAT",
    "LESSON_VERSION",
    "MOTION_KINDS",
    "STEP_TOGGLES",
    "TABS",
    "TIMELINE_FITS",
    "Lesson",
    "Motion",
    "Step",
    "is_lesson_data",
    "is_lesson_file",
    "lesson_from_dict",
    "lesson_path",
    "list_lessons",
    "load_lesson",
]

LESSON_FORMAT = "ikplay-lesson"
"""the ``"format"`` value that marks a lesson file (a scene file has none)."""
LESSON_VERSION = 1
"""the lesson format version this build writes (and the newest it reads)."""
LESSONS_DIR = shipped_dir("assets") / "lessons"
DEFAULT_LESSON = "lecture"

CONCEPTS: tuple[tuple[str, str], ...] = (
    ("scene-over-time", "an animation is a scene(t); IK poses the figure frame by frame"),
    ("root", "the root's global transform (a 6-DOF free joint)"),
    ("tree", "bodies as a tree, inboard / outboard links"),
    ("loops-break-tree", "a closed loop is a tree plus a closure constraint"),
    ("joint-kinds", "pin (1 DOF), ball (3), prism (1); counting DOF"),
    ("joint-transform", "a joint's transform: translate to the joint, move, translate back"),
    ("fk-compose", "FK composes transforms up the tree to world"),
    ("ik-problem", "IK: given a goal for an end effector, find the DOF"),
    ("two-link-fk", "the Z-up 2-segment arm's forward kinematics"),
    ("two-link-ik", "its direct solution, and why direct IK does not generalise"),
    ("multiple-solutions", "several separate configurations (elbow up / down)"),
    ("solution-families", "connected solutions: a redundant arm's 1-D family"),
    ("infeasible", "infeasible regions (out of reach, the annulus' hole, limits)"),
    ("warm-start", "start each frame from the previous one"),
    ("error-metric", "the error: goal minus current"),
    ("jacobian", "the Jacobian as the partial derivatives"),
    ("newton", "Newton's step Δθ = J⁻¹ Δp"),
    ("cspace-line", "the configuration-space section θ(c) = θ₀ + c·θ*"),
    ("singular", "a singular J; the SVD pseudo-inverse"),
    ("linearisation", "the linearisation changes as θ moves (iterate)"),
    ("prism-jacobian", "a prismatic joint's column (its axis)"),
    ("ball-rodrigues", "ball joints as rotation vectors (Rodrigues)"),
    ("ball-jacobian", "the ball joint's small-rotation Jacobian beside the exact one"),
    ("naive-concat", "why local Jacobians can't simply be concatenated"),
    ("world-jacobian", "composing Jacobians in the world frame"),
    ("finite-differences", "the quick and dirty finite-difference Jacobian"),
    ("ccd", "cyclic coordinate descent, until good enough or out of time"),
    ("com", "centre of mass (and height) goals"),
    ("foot-plants", "planted feet"),
    ("joint-limits", "joint limits"),
    ("multi-criteria", "several goals and chains, weights"),
    ("smoothness", "smoothness over time, control points as DOF"),
    ("choosing", "choosing among solutions"),
    ("no-solution", "robustness when there is no solution"),
    ("contradictory", "contradictory goals: the weighted compromise"),
    ("constrained-interpolation", "interpolation that respects constraints"),
    ("rest-prior", "a prior on good configurations"),
    ("priorities", "strict priorities (beyond the lecture)"),
)
"""the lecture's concepts in its order (issue 14): (id, what it is). The one list in code."""
CONCEPT_IDS: tuple[str, ...] = tuple(c for c, _ in CONCEPTS)

TABS = ("Solutions", "Jacobian", "C-space", "Section")
"""the analysis window's tabs a step may bring to the front."""
MOTION_KINDS = ("drag", "sweep", "iterate", "timeline")
TIMELINE_FITS = ("track", "spline")
USER_TOGGLES = ("panels", "present", "fullscreen", "show_help")
"""toggles that stay the user's: a step never changes them (it keeps the presenter's screen)."""
STEP_TOGGLES: tuple[str, ...] = tuple(
    f.name
    for f in dataclasses.fields(__import__("app.base.state", fromlist=["UiToggles"]).UiToggles)
    if f.type in ("bool", bool) and f.name not in USER_TOGGLES
)
"""the :class:`app.base.state.UiToggles` a step's ``"view"`` may set."""
_STEP_KEYS = ("id", "title", "text", "concepts", "formulas", "scene", "solver", "goals", "targets", "q", "solve", "use_limits", "rest_weight", "camera", "view", "tab", "motion")  # fmt: skip
_ID = re.compile(r"^[a-z0-9][a-z0-9_-]*$")
MAX_STEPS = 500


@dataclass(frozen=True)
class Motion:
    """A scripted motion (see the module docstring); ``path`` (k, 3) metres for drag / timeline."""

    kind: str
    duration: float
    goal: int = 0
    path: tuple[tuple[float, float, float], ...] = ()
    joint: int = 0
    start: float | None = None
    end: float = 0.0
    count: int = 0
    fit: str = "track"


@dataclass(frozen=True, eq=False)
class Step:
    """One validated step: its words and everything needed to set the app up."""

    id: str
    title: str
    text: tuple[str, ...]
    """paragraphs; one starting with "• " or "- " is a bullet."""
    concepts: tuple[str, ...]
    formulas: tuple[str, ...]
    scene_ref: str
    scene: scene_io.Scene
    solver: str | None = None
    solver_params: dict[str, Any] = field(default_factory=dict)
    goals: tuple[int, ...] | None = None
    """the scene's goals kept (indices), None = all."""
    targets: tuple[tuple[float, float, float] | None, ...] = ()
    q: tuple[float, ...] | None = None
    solve: bool = True
    use_limits: bool | None = None
    rest_weight: float | None = None
    camera: dict[str, Any] = field(default_factory=dict)
    view: dict[str, bool] = field(default_factory=dict)
    tab: str | None = None
    motion: Motion | None = None


@dataclass(frozen=True, eq=False)
class Lesson:
    """A validated lesson: its steps in order."""

    name: str
    title: str
    description: str
    steps: tuple[Step, ...]
    source: Path | None = None

    def index_of(self, step: int | str) -> int:
        """A step's index from its index (0-based) or id; UnknownNameError lists the ids."""
        if isinstance(step, int) and 0 <= step < len(self.steps):
            return step
        for k, s in enumerate(self.steps):
            if s.id == step:
                return k
        from ikcore.errors import unknown_name

        raise unknown_name(f"step (0..{len(self.steps) - 1} or id)", step, [s.id for s in self.steps])


# =====================================================================================================
# reading and validating
# =====================================================================================================


def is_lesson_data(data: Any) -> bool:
    """True when a parsed JSON document is a lesson (it says ``"format": "ikplay-lesson"``)."""
    return isinstance(data, dict) and data.get("format") == LESSON_FORMAT


def is_lesson_file(path: str | Path) -> bool:
    """True when ``path`` is a readable JSON file marked as a lesson (False for anything else)."""
    p = Path(path)
    if p.suffix.lower() != ".json" or not p.is_file():
        return False
    try:
        return is_lesson_data(parse_json(read_text(p, what="lesson file"), str(p)))
    except FileFormatError:
        return False


def lesson_path(name: str | Path) -> Path:
    """A shipped lesson by name (``"lecture"`` → ``assets/lessons/lecture.json``) or a path."""
    p = Path(name)
    if p.suffix or len(p.parts) > 1 or p.exists():
        return p
    path = LESSONS_DIR / f"{name}.json"
    if not path.is_file():
        from ikcore.errors import unknown_name

        raise unknown_name("lesson", str(name), [n for n, _ in list_lessons()])
    return path


def list_lessons() -> list[tuple[str, str]]:
    """(name, title) of every shipped lesson (File › Lessons); an unreadable one shows why."""
    out = []
    for f in sorted(LESSONS_DIR.glob("*.json")) if LESSONS_DIR.is_dir() else []:
        try:
            d = parse_json(read_text(f, what="lesson file"), str(f))
            title = d.get("title", f.stem) if isinstance(d, dict) else f.stem
        except FileFormatError as exc:
            title = f"(unreadable: {exc})"
        out.append((f.stem, str(title)))
    return out


def load_lesson(name_or_path: str | Path) -> Lesson:
    """Read and validate a lesson (a shipped name or a file). Raises FileFormatError (every
    problem, located) or UnknownNameError (an unknown shipped name, listing the known ones)."""
    p = lesson_path(name_or_path)
    text = read_text(p, what="lesson file")
    return lesson_from_dict(parse_json(text, str(p)), location=str(p), base_dir=p.parent, source=p)


def _version(p: Problems, d: dict[str, Any]) -> None:
    if d.get("format") != LESSON_FORMAT:
        p.add("$.format", f'must be "{LESSON_FORMAT}" (this is how a lesson file is recognised)')
    v = d.get("version")
    if "version" not in d:
        p.add("$.version", f"missing 'version' (this build writes version {LESSON_VERSION})")
    elif isinstance(v, bool) or not isinstance(v, int) or v < 1:
        p.add("$.version", f"must be a positive integer, got {v!r}")
    elif v > LESSON_VERSION:
        p.add(
            "$.version",
            f"lesson version {v} is newer than this build reads (up to {LESSON_VERSION}); update ikplay",
        )


def lesson_from_dict(
    data: Any, *, location: str = "", base_dir: str | Path | None = None, source: str | Path | None = None
) -> Lesson:
    """Validate a lesson dict and build the :class:`Lesson` (FileProblemsError lists every
    problem found, each located by file, step index and id, and field)."""
    p = Problems(location)
    bad = tree_problem(data, "$")
    if bad is not None:
        p.add(*bad)
        p.raise_if_any()
    d = p.mapping(data, "$")
    p.raise_if_any()
    assert d is not None
    _version(p, d)
    p.keys(d, "$", required=("format", "version", "title", "steps"), optional=("name", "description"))
    title = p.string(d.get("title", ""), "$.title") or ""
    description = p.string(d.get("description", ""), "$.description", nonempty=False) or ""
    name = p.string(d.get("name", ""), "$.name", nonempty=False) or (
        Path(source).stem if source else "lesson"
    )
    base = Path(base_dir) if base_dir is not None else Path(".")
    steps: list[Step] = []
    raw = p.array(d.get("steps"), "$.steps", max_len=MAX_STEPS) if "steps" in d else None
    if raw is not None and not raw:
        p.add("$.steps", "a lesson needs at least one step")
    seen: dict[str, int] = {}
    scene_ref, scene = None, None
    scenes: dict[str, Any] = {}
    for k, sr in enumerate(raw or []):
        sid = sr.get("id") if isinstance(sr, dict) else None
        where = f"$.steps[{k}]" + (f"({sid})" if isinstance(sid, str) else "")
        step, scene_ref, scene = _step(p, sr, where, base, scene_ref, scene, scenes)
        if step is None:
            continue
        if step.id in seen:
            p.add(f"{where}.id", f"{step.id!r} is already the id of step {seen[step.id]}; ids must be unique")
        seen[step.id] = k
        steps.append(step)
    p.raise_if_any()
    return Lesson(name, title, description, tuple(steps), Path(source) if source is not None else None)


def _strings(p: Problems, value: Any, where: str, valid: tuple[str, ...], what: str) -> tuple[str, ...]:
    arr = p.array(value, where)
    out = []
    for i, v in enumerate(arr or []):
        s = p.string(v, f"{where}[{i}]")
        if s is None:
            continue
        if s not in valid:
            p.add(f"{where}[{i}]", f"unknown {what} {s!r}; valid: {', '.join(valid)}")
            continue
        out.append(s)
    return tuple(out)


def _text(p: Problems, value: Any, where: str) -> tuple[str, ...]:
    if isinstance(value, str):
        parts = [t.strip() for t in re.split(r"\n\s*\n", value)]
        return tuple(t for t in parts if t)
    arr = p.array(value, where)
    return tuple(s for i, v in enumerate(arr or []) if (s := p.string(v, f"{where}[{i}]")) is not None)


def _open_scene(p: Problems, ref: str, where: str, base: Path, cache: dict[str, Any]) -> Any:
    """The step's scene: a preset name, or a scene file relative to the lesson (the scene
    loader's own located problems are reported under the step, for every step naming it)."""
    path = base / ref
    key = str(path.resolve()) if Path(ref).suffix else ref
    if key not in cache:
        problems: list[str] = []
        sc = None
        try:
            sc = scene_io.load_scene(path if Path(ref).suffix else opening.preset_path(ref))
        except FileFormatError as exc:
            problems = [f"scene {ref!r}: {loc + ': ' if loc else ''}{msg}" for loc, msg in problems_of(exc)]
        except IkError as exc:  # an unknown preset lists the presets
            problems = [f"{exc} (or a scene file relative to the lesson, e.g. scenes/arm.json)"]
        cache[key] = (sc, problems)
    sc, problems = cache[key]
    for msg in problems:
        p.add(where, msg)
    return sc


def _step(
    p: Problems, raw: Any, where: str, base: Path, prev_ref: str | None, prev_scene: Any, scenes: dict
) -> tuple[Step | None, str | None, Any]:
    d = p.mapping(raw, where)
    if d is None:
        return None, prev_ref, prev_scene
    n_before = len(p.items)
    p.keys(d, where, required=("id", "title"), optional=[k for k in _STEP_KEYS if k not in ("id", "title")])
    sid = p.string(d.get("id"), f"{where}.id") if "id" in d else None
    if sid is not None and not _ID.match(sid):
        p.add(f"{where}.id", f"{sid!r}: use lower-case letters, digits, '-' and '_' (e.g. two-link-fk)")
    title = p.string(d.get("title"), f"{where}.title") if "title" in d else None
    if title and "\n" in title:
        p.add(f"{where}.title", "must be one line")
    text = _text(p, d.get("text", []), f"{where}.text")
    concepts = _strings(p, d.get("concepts", []), f"{where}.concepts", CONCEPT_IDS, "concept")
    formulas = _strings(p, d.get("formulas", []), f"{where}.formulas", FORMULA_IDS, "formula")
    ref, scene = prev_ref, prev_scene
    if "scene" in d:
        r = p.string(d["scene"], f"{where}.scene")
        if r is not None:
            ref, scene = r, _open_scene(p, r, f"{where}.scene", base, scenes)
    elif prev_ref is None:
        p.add(f"{where}.scene", "the first step must name its scene (a preset such as two_link, or a file)")
    model = scene.model if scene is not None else None
    solver, params = None, {}
    if "solver" in d:
        sv = d["solver"]
        if isinstance(sv, str):
            solver = sv
        elif (sd := p.mapping(sv, f"{where}.solver")) is not None:
            p.keys(sd, f"{where}.solver", required=("name",), optional=("params",))
            solver = p.string(sd.get("name"), f"{where}.solver.name") if "name" in sd else None
            params = copy.deepcopy(p.mapping(sd.get("params", {}), f"{where}.solver.params") or {})
        if solver is not None:
            scene_fields.check_solver(p, solver, params, f"{where}.solver")
    keep = None
    goals = scene.goals if scene is not None else ()
    if "goals" in d and (arr := p.array(d["goals"], f"{where}.goals")) is not None:
        keep = tuple(
            i for k, v in enumerate(arr) if (i := p.integer(v, f"{where}.goals[{k}]", minimum=0)) is not None
        )
        if scene is not None:
            for k, i in enumerate(keep):
                if i >= len(goals):
                    p.add(f"{where}.goals[{k}]", f"the scene {ref!r} has goals 0..{len(goals) - 1}")
            if not keep:
                p.add(f"{where}.goals", "keep at least one goal")
            goals = tuple(goals[i] for i in keep if i < len(goals))
    targets: list = []
    if "targets" in d and (arr := p.array(d["targets"], f"{where}.targets")) is not None:
        for i, t in enumerate(arr):
            w = f"{where}.targets[{i}]"
            if t is None:
                targets.append(None)
                continue
            if scene is not None and i >= len(goals):
                p.add(w, f"the scene {ref!r} has {len(goals)} goal(s) (targets[0..{len(goals) - 1}])")
                continue
            if scene is not None and goals[i].kind not in (GoalKind.POSITION, GoalKind.POSE, GoalKind.COM):
                p.add(
                    w, f"goal {i} is a {goals[i].kind.value} goal; only position, pose and com targets move"
                )
                continue
            v = p.vector(t, w, 3, bound=MAX_REACH)
            targets.append(None if v is None else tuple(float(x) for x in v))
    q = None
    if d.get("q") is not None and model is not None:
        v = p.vector(d["q"], f"{where}.q", model.nq, bound=MAX_LENGTH)
        q = None if v is None else tuple(float(x) for x in v)
    flags = {}
    for key in ("solve", "use_limits"):
        if key in d:
            flags[key] = p.boolean(d[key], f"{where}.{key}")
    rest = p.number(d["rest_weight"], f"{where}.rest_weight", minimum=0.0) if "rest_weight" in d else None
    camera = _camera(p, d["camera"], f"{where}.camera") if "camera" in d else {}
    view: dict[str, bool] = {}
    if "view" in d and (vd := p.mapping(d["view"], f"{where}.view")) is not None:
        for k2, v2 in vd.items():
            if k2 not in STEP_TOGGLES:
                why = " (the presenter's own)" if k2 in USER_TOGGLES else ""
                p.add(f"{where}.view.{k2}", f"not a step toggle{why}; valid: {', '.join(STEP_TOGGLES)}")
            elif (b := p.boolean(v2, f"{where}.view.{k2}")) is not None:
                view[k2] = b
    tab = None
    if "tab" in d and (tab := p.string(d["tab"], f"{where}.tab")) is not None and tab not in TABS:
        p.add(f"{where}.tab", f"unknown tab {tab!r}; valid: {', '.join(TABS)}")
    motion = _motion(p, d["motion"], f"{where}.motion", model, view) if "motion" in d else None
    if scene is not None and solver is not None and len(p.items) == n_before:  # as a scene is checked:
        try:  # the solver must take the step's goals (else opening the step could not solve)
            trial = dataclasses.replace(scene, solver=solver, solver_params=params, goals=goals)
            scene_fields.check_scene_solver(trial, p.file)
        except FileFormatError as exc:
            for _, msg in problems_of(exc):
                p.add(f"{where}.solver", msg)
    if sid is None or title is None:
        return None, ref, scene
    step = Step(
        id=sid,
        title=title,
        text=text,
        concepts=concepts,
        formulas=formulas,
        scene_ref=ref or "",
        scene=scene,
        solver=solver,
        solver_params=params,
        goals=keep,
        targets=tuple(targets),
        q=q,
        solve=flags.get("solve", True) is not False,
        use_limits=flags.get("use_limits"),
        rest_weight=rest,
        camera=camera,
        view=view,
        tab=tab,
        motion=motion,
    )
    return step, ref, scene


def _camera(p: Problems, raw: Any, where: str) -> dict[str, Any]:
    d = p.mapping(raw, where)
    if d is None:
        return {}
    out = {k: v for k, v in d.items() if k != "view"}
    if "view" in d and (v := p.string(d["view"], f"{where}.view")) is not None:
        if v not in VIEWS:
            p.add(f"{where}.view", f"unknown view {v!r}; valid: {', '.join(VIEWS)}")
        out["view"] = v
    cam = check_camera(p, {k: v for k, v in d.items() if k != "view"}, where)  # the scene's checks
    return {**cam, **({"view": out["view"]} if "view" in out else {})}


def _motion(p: Problems, raw: Any, where: str, model: Any, view: dict[str, bool]) -> Motion | None:
    d = p.mapping(raw, where)
    if d is None:
        return None
    kind = p.string(d.get("kind"), f"{where}.kind") if "kind" in d else None
    if kind is None:
        p.add(f"{where}.kind", f"say which motion: {', '.join(MOTION_KINDS)}")
        return None
    if kind not in MOTION_KINDS:
        p.add(f"{where}.kind", f"unknown motion {kind!r}; valid: {', '.join(MOTION_KINDS)}")
        return None
    keys = {
        "drag": (("path", "duration"), ("goal",)),
        "sweep": (("joint", "to", "duration"), ("from",)),
        "iterate": (("count", "duration"), ()),
        "timeline": (("path", "duration"), ("fit", "goal")),
    }[kind]
    p.keys(d, where, required=("kind", *keys[0]), optional=keys[1])
    n_before = len(p.items)
    dur = p.number(d.get("duration"), f"{where}.duration", positive=True, maximum=600.0)
    out: dict[str, Any] = {}
    if kind in ("drag", "timeline"):
        arr = p.array(d.get("path"), f"{where}.path", max_len=10_000)
        if arr is not None and len(arr) < 2:
            p.add(f"{where}.path", "needs at least 2 points")
        pts = [p.vector(v, f"{where}.path[{i}]", 3, bound=MAX_REACH) for i, v in enumerate(arr or [])]
        out["path"] = tuple(tuple(float(x) for x in v) for v in pts if v is not None)
        out["goal"] = p.integer(d.get("goal", 0), f"{where}.goal", minimum=0)
        if kind == "timeline":
            fit = p.string(d.get("fit", "track"), f"{where}.fit")
            if fit is not None and fit not in TIMELINE_FITS:
                p.add(f"{where}.fit", f"unknown fit {fit!r}; valid: {', '.join(TIMELINE_FITS)}")
            out["fit"] = fit
    elif kind == "sweep":
        j = d.get("joint")
        if isinstance(j, str) and model is not None:
            if j not in model.dof_names:
                p.add(f"{where}.joint", f"unknown joint {j!r}; valid: {', '.join(model.dof_names)}")
            else:
                out["joint"] = model.dof_names.index(j)
        elif isinstance(j, int) and not isinstance(j, bool) and model is not None:
            if not 0 <= j < model.nq:
                p.add(f"{where}.joint", f"q index {j} out of range 0..{model.nq - 1}")
            out["joint"] = j
        elif model is not None:
            p.add(f"{where}.joint", "must be a q index or a DOF name")
        out["end"] = p.number(d.get("to"), f"{where}.to", bound=MAX_LENGTH)
        if "from" in d:
            out["start"] = p.number(d["from"], f"{where}.from", bound=MAX_LENGTH)
    else:
        out["count"] = p.integer(d.get("count"), f"{where}.count", minimum=1, maximum=10_000)
        if not view.get("step_mode"):
            p.add(where, 'an "iterate" motion steps the solver: the step needs "view": {"step_mode": true}')
    if len(p.items) > n_before or dur is None:
        return None
    return Motion(kind=kind, duration=float(dur), **{k: v for k, v in out.items() if v is not None})
