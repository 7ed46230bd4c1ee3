"""Opening any file a user gives (scene, URDF or DH) as a scene, and the shipped preset scenes.

:func:`open_file` is the one loader behind ``ikplay check``, ``ikplay render`` and the window's
File > Open: :func:`file_kind` decides what a file is, a robot file becomes :func:`robot_scene`
(the robot at rest with a goal on its natural end effector). :func:`preset_path` and
:func:`list_presets` find the scenes shipped in ``assets/scenes`` (:data:`ASSETS_DIR`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from ..errors import FileFormatError
from ..problem import (
    Goal,
    pose_goal,
)
from ..resources import shipped_dir
from ._reading import parse_json, read_text
from .scene import Scene, load_scene
from .scene_fields import check_scene_solver
from .visuals import RobotVisuals

__all__ = ["ASSETS_DIR", "FILE_KINDS", "file_kind", "list_presets", "open_file", "preset_path", "robot_scene"]


#: The shipped assets folder (scenes in ``scenes/``, robot files in ``robots/``): package data of an
#: installed ikplay, the checkout's ``assets/`` in a source tree (:func:`ikcore.resources.shipped_dir`).
ASSETS_DIR = shipped_dir("assets")


#: Menu order of the shipped presets (files not listed come after, alphabetically).
PRESET_ORDER = (
    "two_link",
    "two_link_unequal",
    "three_link_planar",
    "chain10",
    "panda",
    "panda_dh",
    "ur5",
    "humanoid",
    "four_bar",
    "ball_joint",
    "ball_arm",
    "prism_arm",
    "gantry",
    "telescoping",
    "tentacle",
)


# =====================================================================================================
# one dispatch for every file a user may open: ikplay check, ikplay render and the window
# =====================================================================================================

#: Names ``file_kind`` gives, and what each is read as.
FILE_KINDS = {
    "scene": "a scene file (JSON)",
    "urdf": "a URDF robot (XML)",
    "dh": "a DH table (text)",
    "dh_json": "a DH table (JSON)",
}


def _sniff(text: str) -> str:
    head = text.lstrip()[:1]
    return "urdf" if head == "<" else "json" if head == "{" else "dh"


def file_kind(path: str | os.PathLike[str], text: str | None = None) -> str:
    """What a file is (a key of :data:`FILE_KINDS`), from its name and, where the name does not
    say, its content. Refuses (FileFormatError) kinds that are not read at all.

    ``.urdf`` / ``.xml`` → URDF; ``.dh`` → DH text table; ``.json`` → a DH table when it says
    ``"format": "dh"``, else a scene; ``.xacro``, ``.toml``, ``.yaml`` are refused with what to do;
    any other name is read (a regular file only, as every loader does) and decided by its first
    character: ``<`` URDF, ``{`` JSON, else a DH text table. ``text`` is the file's content when
    the caller has already read it.
    """
    p = Path(path)
    name = p.name.lower()
    suffix = p.suffix.lower()
    if name.endswith(".xacro"):
        raise FileFormatError(
            "xacro macros are not expanded here; expand the file first "
            f"(xacro {p.name} > {p.name[: -len('.xacro')] or 'robot'}.urdf) and open the .urdf",
            str(p),
        )
    if suffix in (".toml", ".yaml", ".yml"):
        raise FileFormatError(
            f"{suffix} files are not supported; scenes are JSON (.json), robots .urdf or .dh", str(p)
        )
    if suffix in (".urdf", ".xml"):
        return "urdf"
    if suffix == ".dh":
        return "dh"
    if text is None and suffix != ".json":
        text = read_text(p, what="file")
    kind = "json" if suffix == ".json" else _sniff(text or "")
    if kind != "json":
        return kind
    if text is None:
        text = read_text(p, what="file")
    data = parse_json(text, str(p))
    return "dh_json" if isinstance(data, dict) and data.get("format") == "dh" else "scene"


def open_file(path: str | os.PathLike[str], *, root_free: bool = False) -> Scene:
    """Open any file a user may give — scene, URDF or DH (JSON or text) — as a
    :class:`~ikcore.io.scene.Scene`.

    The one loader behind ``ikplay check``, ``ikplay render`` and the window's File > Open, so
    what one accepts the others open, and what one refuses the others refuse with the same
    located message. A robot file (URDF / DH) becomes :func:`robot_scene`. Raises
    :class:`~ikcore.errors.FileFormatError` (FileProblemsError: every problem, located).
    """
    p = Path(path)
    kind = file_kind(p)
    if kind == "scene":
        return load_scene(p)
    return robot_scene(p, "urdf" if kind == "urdf" else "dh", root_free=root_free)


def robot_scene(path: str | os.PathLike[str], key: str, *, root_free: bool = False) -> Scene:
    """A URDF (``key="urdf"``) or DH (``key="dh"``) file opened on its own: the robot at rest, the
    LM solver, and a goal on its natural end effector
    (:func:`~ikcore.io.end_effector.natural_end_effector`: the tip of the longest movable chain or the
    frame its gripper hangs from, never a finger) — a full pose goal when at least 6 degrees of
    freedom move that site, else a position goal (a 2-link arm cannot hold a 6-D pose) — placed
    where that site is, so the arm starts solved.

    The scene keeps the file as a reference (``{"urdf": name}``), so saving it writes a small
    scene that points at the robot file.
    """
    from ..kinematics import forward_kinematics, site_transforms
    from ..problem import position_goal
    from .dh_file import load_dh
    from .end_effector import natural_end_effector
    from .urdf import import_urdf

    p = Path(path)
    ref: dict[str, Any] = {key: p.name}
    warnings: tuple[str, ...] = ()
    visuals: RobotVisuals | None = None
    if key == "urdf":
        if root_free:
            ref["root_free"] = True
        imp = import_urdf(p, root_free=root_free)
        m, warnings, visuals = imp.model, tuple(imp.warnings), imp.visuals
    else:
        m = load_dh(p)
    goals: tuple[Goal, ...] = ()
    site = natural_end_effector(m)
    if site is not None:
        s = m.site_index(site)
        T = site_transforms(m, forward_kinematics(m, m.rest), [s])[0]
        full = int(m.dof_mask[m.site_body[s]].sum()) >= 6
        goals = (pose_goal(site, T) if full else position_goal(site, T[:3, 3]),)
    scene = Scene(
        model=m,
        goals=goals,
        solver="lm",
        description=f"{p.name} ({key.upper()})",
        source=p,
        name=p.stem,
        model_ref=ref,
        warnings=warnings,
        visuals=visuals,
    )
    check_scene_solver(scene, str(p))
    return scene


# =====================================================================================================
# presets
# =====================================================================================================


def preset_path(name: str) -> Path:
    """Path of a shipped preset scene by name (``"panda"`` → ``assets/scenes/panda.json``)."""
    path = ASSETS_DIR / "scenes" / f"{name}.json"
    if not path.is_file():
        from ..errors import unknown_name

        raise unknown_name("preset", name, [n for n, _, _ in list_presets()])
    return path


def list_presets(directory: str | os.PathLike[str] | None = None) -> list[tuple[str, str, Path]]:
    """``(name, description, path)`` of every scene in ``assets/scenes`` (menu order).

    Reads only each file's ``description`` (cheap: no model is built). A file that cannot be read
    is listed with its error as the description, so the menu shows why it is broken.
    """
    folder = Path(directory) if directory is not None else ASSETS_DIR / "scenes"
    if not folder.is_dir():
        return []
    files = sorted(folder.glob("*.json"))
    rank = {n: i for i, n in enumerate(PRESET_ORDER)}
    files.sort(key=lambda f: (rank.get(f.stem, len(rank)), f.stem))
    out = []
    for f in files:
        try:
            d = parse_json(read_text(f, what="scene file"), str(f))
            desc = d.get("description", "") if isinstance(d, dict) else ""
            desc = desc if isinstance(desc, str) else ""
        except FileFormatError as exc:
            desc = f"(unreadable: {exc})"
        out.append((f.stem, desc, f))
    return out
