"""Where the folders that ship with ikplay are: ``assets/`` (scenes, robots, sessions, examples,
lessons) and ``shaders/`` (GLSL).

The repository keeps both at its top level. The build (``setup.py``) ships each one inside a
package as package data, so an installed ikplay — ``pip install .``, ``pipx install``, a wheel,
``pip install git+…`` — finds them through that package with :mod:`importlib.resources`, from any
working directory:

=========  ===========================  ==============================================
folder     installed (wheel)            source checkout / editable install (``make``)
=========  ===========================  ==============================================
assets     ``<ikcore>/_data/assets``    ``<checkout>/assets`` (beside ``ikcore/``)
shaders    ``<app>/_data/shaders``      ``<checkout>/shaders`` (beside ``app/``)
=========  ===========================  ==============================================

Only the package's own location is used, never the current directory. This module imports
only the standard library and :mod:`ikcore.errors`; looking up ``"shaders"`` resolves the ``app`` package, which
only the viewer (``app/render/shaders.py``) does.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from .errors import unknown_name

__all__ = ["SHIPPED", "shipped_dir", "shipped_dir_candidates"]

#: shipped folder -> the package that carries it (``setup.py``'s ``DATA`` maps the same folders).
SHIPPED: dict[str, str] = {"assets": "ikcore", "shaders": "app"}


def shipped_dir_candidates(folder: str) -> tuple[Path, Path]:
    """``(installed, checkout)``: the two places :func:`shipped_dir` looks for ``folder``.

    ``installed`` is ``<package>/_data/<folder>`` (where a wheel puts it), ``checkout`` is
    ``<folder>`` beside the package's directory (the repository layout, used only when a
    ``pyproject.toml`` sits beside it too). Raises
    :class:`~ikcore.errors.UnknownNameError` for a folder that is not shipped.
    """
    if folder not in SHIPPED:
        raise unknown_name("shipped folder", folder, SHIPPED)
    # pip and pipx always install unpacked, so the package is a directory on disk
    package_dir = Path(str(files(SHIPPED[folder])))
    return package_dir / "_data" / folder, package_dir.parent / folder


def shipped_dir(folder: str) -> Path:
    """The directory of the shipped ``folder`` (``"assets"`` or ``"shaders"``).

    The installed location when it exists, else the checkout's; when neither exists (a broken
    install) the installed path is returned, so the caller's "not found" message names the place
    a correct install has it.
    """
    installed, checkout = shipped_dir_candidates(folder)
    if installed.is_dir():
        return installed
    # the checkout's folder only inside a checkout (its pyproject.toml beside it): an installed
    # package's parent is site-packages, where a top-level "assets" may belong to anyone
    if checkout.is_dir() and (checkout.parent / "pyproject.toml").is_file():
        return checkout
    return installed
