"""The one part of the build pyproject.toml cannot say: ship the top-level data folders in packages.

The repository keeps ``assets/`` and ``shaders/`` at its top level. A wheel (``pip install .``,
``pipx install``, ``pip install git+…``) has no top level, so each folder is mapped into a package
as package data — ``assets/`` → ``ikcore/_data/assets``, ``shaders/`` → ``app/_data/shaders`` —
where :func:`ikcore.resources.shipped_dir` finds it through :mod:`importlib.resources`. Keep
:data:`DATA` in step with ``ikcore.resources.SHIPPED`` (``tests/test_install.py`` builds the wheel
and runs it from another folder). Everything else is declared in pyproject.toml.

Every folder below a data folder (``scenes``, ``examples``, a future ``lessons/…``) is listed as a
data-only package of its own, so setuptools neither warns about nor drops it; ``.py`` files there
(the example solvers) ship as files, never as modules.
"""

import os

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

#: package that carries a folder -> the folder in the repository
DATA = {"ikcore._data.assets": "assets", "app._data.shaders": "shaders"}
#: not shipped: the README's pictures, and the script that regenerates the preset files
SKIP_DIRS = {"readme", "__pycache__"}
SKIP_FILES = ["generate.py", "*.pyc"]


def data_packages() -> dict[str, str]:
    """Every data package -> its folder: each DATA folder and every folder below it."""
    out = {}
    for package, folder in DATA.items():
        for root, dirs, _ in os.walk(folder):
            dirs[:] = sorted(d for d in dirs if d not in SKIP_DIRS and not d.startswith("."))
            rel = os.path.relpath(root, folder)
            out[package if rel == "." else f"{package}.{rel.replace(os.sep, '.')}"] = root
    return out


class DataOnlyBuildPy(build_py):
    """``build_py`` that copies the data packages' files but none of their ``.py`` files as
    modules (the example solvers ship as data, ``assets/generate.py`` not at all)."""

    def find_package_modules(self, package, package_dir):
        if package in PACKAGES_DATA:
            return []
        return super().find_package_modules(package, package_dir)


PACKAGES_DATA = data_packages()

setup(
    packages=[*find_packages(include=["ikcore", "ikcore.*", "app", "app.*"]), *PACKAGES_DATA],
    package_dir=PACKAGES_DATA,
    package_data={package: ["*"] for package in PACKAGES_DATA},
    exclude_package_data={package: SKIP_FILES for package in PACKAGES_DATA},
    cmdclass={"build_py": DataOnlyBuildPy},
)
