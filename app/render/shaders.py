"""Load GLSL programs from the shipped ``shaders/`` folder by name.

A program ``name`` is made of ``shaders/<name>.vert.glsl`` and ``shaders/<name>.frag.glsl``
(GLSL 330 core); either stage can be taken from another file with ``vertex=`` / ``fragment=``.
"""

from __future__ import annotations

from pathlib import Path

import moderngl

from ikcore.resources import shipped_dir

SHADER_DIR = shipped_dir("shaders")
"""``app/_data/shaders`` in an installed ikplay, ``<checkout>/shaders`` in a source tree
(:func:`ikcore.resources.shipped_dir`)."""


class ShaderError(RuntimeError):
    """A shader file is missing or does not compile/link; the message names the file."""


def shader_path(stem: str, stage: str) -> Path:
    """Path of ``<stem>.<stage>.glsl`` (stage ``"vert"`` or ``"frag"``) in :data:`SHADER_DIR`."""
    return SHADER_DIR / f"{stem}.{stage}.glsl"


def load_source(stem: str, stage: str) -> str:
    """Source text of ``shaders/<stem>.<stage>.glsl``.

    Raises :class:`ShaderError` naming the expected path if the folder or file is missing.
    """
    if not SHADER_DIR.is_dir():
        raise ShaderError(
            f"shader folder not found: {SHADER_DIR}: this ikplay installation is incomplete; "
            "reinstall it (pip install --force-reinstall ikplay, or `make setup` in a checkout)"
        )
    path = shader_path(stem, stage)
    if not path.is_file():
        have = sorted(p.name for p in SHADER_DIR.glob("*.glsl"))
        raise ShaderError(f"shader file not found: {path}; available: {', '.join(have)}")
    return path.read_text(encoding="utf-8")


def load_program(
    ctx: moderngl.Context, name: str, *, vertex: str | None = None, fragment: str | None = None
) -> moderngl.Program:
    """Compile and link ``shaders/<name>.vert.glsl`` + ``shaders/<name>.frag.glsl``.

    Args:
        ctx: the moderngl context.
        name: program name (the default stem of both stages).
        vertex: stem of the vertex stage if it is not ``name``.
        fragment: stem of the fragment stage if it is not ``name``.
    """
    vs_stem, fs_stem = vertex or name, fragment or name
    vs = load_source(vs_stem, "vert")
    fs = load_source(fs_stem, "frag")
    try:
        return ctx.program(vertex_shader=vs, fragment_shader=fs)
    except moderngl.Error as exc:
        raise ShaderError(
            f"program {name!r} ({shader_path(vs_stem, 'vert').name} + "
            f"{shader_path(fs_stem, 'frag').name}) failed to build: {exc}"
        ) from exc
