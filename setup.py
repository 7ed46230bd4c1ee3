"""The one part of the build pyproject.toml cannot say: ship the top-level data folders in packages.

The repository keeps ``assets/`` and ``shaders/`` at its top level. A wheel (``pip install .``,
``pipx install``, ``pip install git+…``) has no top level, so each folder is mapped into a package
as package data — ``assets/`` → ``ikcore/_data/assets``, ``shaders/`` → ``app/_data/shaders`` —
where :func:`ikcore.resources.shipped_dir` finds it through :mod:`importlib.resources`. Keep
:data:`DATA` in step with ``ikcore.resources.SHIPPED`` (``tests/test_install.py`` builds the wheel
and runs it from another folder). Everything else is declared in pyproject.toml.
"""

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

#: package that carries the folder -> (the folder in the repository, the files it ships)
DATA: dict[str, tuple[str, list[str]]] = {
    "ikcore._data.assets": (
        "assets",
        [
            "scenes/*.json",
            "robots/*",
            "sessions/*",
            "examples/*.py",
            "lessons/**/*",
        ],
    ),
    "app._data.shaders": ("shaders", ["*.glsl"]),
}


class DataOnlyBuildPy(build_py):
    """``build_py`` that copies the data folders' files but none of their ``.py`` files as modules
    (``assets/generate.py`` is a repository tool; the example solvers ship as data above)."""

    def find_package_modules(self, package, package_dir):
        if package in DATA:
            return []
        return super().find_package_modules(package, package_dir)


setup(
    packages=[*find_packages(include=["ikcore", "ikcore.*", "app", "app.*"]), *DATA],
    package_dir={pkg: folder for pkg, (folder, _) in DATA.items()},
    package_data={pkg: files for pkg, (_, files) in DATA.items()},
    exclude_package_data={pkg: ["**/__pycache__/*", "**/*.pyc"] for pkg in DATA},
    cmdclass={"build_py": DataOnlyBuildPy},
)
