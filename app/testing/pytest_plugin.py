"""The ``golden`` pytest fixture: compare an image with a golden PNG stored beside the test.

Enable it in a ``conftest.py`` with ``pytest_plugins = ["app.testing.pytest_plugin"]`` (the
project's ``tests/conftest.py`` does), or on the command line with
``-p app.testing.pytest_plugin``. Then::

    def test_my_view(golden):
        image = render_state(...)            # (H, W, 3) uint8, a PIL image, PNG bytes or a path
        golden.check(image, "my_view")       # compares with goldens/my_view.png beside this file

Options:

* ``--update-goldens`` — write the image as the new golden when it is missing or differs beyond
  the tolerance (goldens within tolerance are left alone, so re-running does not churn files);
  the test passes and the terminal summary lists what was written.
* ``--golden-artifacts DIR`` — where failures write ``NAME.actual.png``, ``NAME.expected.png``
  and the highlighted ``NAME.diff.png`` (default ``test-artifacts/goldens`` under the rootdir).

A missing golden fails (with the image written to the artifacts folder) unless
``--update-goldens`` is given: a test without its golden checks nothing.

The criterion (per-pixel ``tolerance``, ``max_fraction`` of differing pixels) and its defaults
are documented in :mod:`app.testing.golden`; each ``check`` may override them.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from app.testing.golden import (
    DEFAULT_MAX_FRACTION,
    DEFAULT_TOLERANCE,
    GoldenMismatchError,
    as_rgb,
    compare_images,
    load_png,
    save_png,
    write_diff_artifacts,
)

_UPDATED = pytest.StashKey[list[str]]()


def pytest_addoption(parser: pytest.Parser) -> None:
    """``--update-goldens`` and ``--golden-artifacts``."""
    group = parser.getgroup("goldens", "golden-image comparison (app.testing.pytest_plugin)")
    group.addoption(
        "--update-goldens",
        action="store_true",
        default=False,
        help="rewrite golden images that are missing or differ beyond tolerance",
    )
    group.addoption(
        "--golden-artifacts",
        default=None,
        metavar="DIR",
        help="folder for actual / expected / diff PNGs of failing golden checks "
        "(default: test-artifacts/goldens under the rootdir)",
    )


def pytest_configure(config: pytest.Config) -> None:
    """Start the list of rewritten goldens."""
    config.stash[_UPDATED] = []


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> None:
    """List the goldens ``--update-goldens`` wrote."""
    updated = config.stash.get(_UPDATED, [])
    if updated:
        terminalreporter.write_sep("-", f"golden images written ({len(updated)})")
        for line in updated:
            terminalreporter.write_line(line)


class GoldenChecker:
    """What the ``golden`` fixture gives a test.

    Attributes:
        directory: where goldens live (``goldens/`` beside the test file).
        artifacts: where failures write their images.
        update: ``--update-goldens`` was given.
        tolerance, max_fraction: defaults for :meth:`check`.
    """

    def __init__(
        self,
        directory: Path,
        artifacts: Path,
        update: bool,
        test_name: str,
        updated: list[str] | None = None,
        tolerance: int = DEFAULT_TOLERANCE,
        max_fraction: float = DEFAULT_MAX_FRACTION,
    ) -> None:
        self.directory = directory
        self.artifacts = artifacts
        self.update = update
        self.test_name = test_name
        self.tolerance = tolerance
        self.max_fraction = max_fraction
        self._updated = updated if updated is not None else []
        self._count = 0

    def path(self, name: str) -> Path:
        """The golden file for ``name``."""
        return self.directory / f"{name}.png"

    def check(
        self,
        image: Any,
        name: str | None = None,
        *,
        tolerance: int | None = None,
        max_fraction: float | None = None,
    ) -> None:
        """Compare ``image`` with the golden ``name`` (default: the test's name, numbered after
        the first check). Raises :class:`~app.testing.golden.GoldenMismatchError` (an AssertionError)
        naming the artifact folder when it does not match."""
        __tracebackhide__ = True
        if name is None:
            name = self.test_name if self._count == 0 else f"{self.test_name}_{self._count}"
        self._count += 1
        if not re.fullmatch(r"[\w.\-]+", name):
            raise ValueError(f"golden name {name!r} must be letters, digits, '_', '-' or '.'")
        tol = self.tolerance if tolerance is None else int(tolerance)
        frac = self.max_fraction if max_fraction is None else float(max_fraction)
        actual = as_rgb(image)
        golden = self.path(name)
        if not golden.is_file():
            if self.update:
                save_png(actual, golden)
                self._updated.append(f"created {golden}")
                return
            arts = write_diff_artifacts(actual, None, self.artifacts, name)
            raise GoldenMismatchError(
                f"no golden image {golden}; the actual image is in {arts['actual'].parent}/ "
                f"({arts['actual'].name}). Run pytest with --update-goldens to create it."
            )
        expected = load_png(golden)
        result = compare_images(actual, expected, tolerance=tol, max_fraction=frac)
        if result.ok:
            return
        if self.update:
            save_png(actual, golden)
            self._updated.append(f"updated {golden}: {result.summary()}")
            return
        arts = write_diff_artifacts(actual, expected, self.artifacts, name, result)
        size = (
            ""
            if result.same_size
            else f" (actual {actual.shape[1]}x{actual.shape[0]}, golden {expected.shape[1]}x{expected.shape[0]})"
        )
        raise GoldenMismatchError(
            f"image {name!r} differs from its golden {golden}{size}: {result.summary()}.\n"
            f"Actual, expected and highlighted diff written to {arts['actual'].parent}/ "
            f"({arts['actual'].name}, {arts['expected'].name}, {arts['diff'].name}).\n"
            "If the change is intended, rerun with --update-goldens."
        )


def _artifacts_dir(config: pytest.Config) -> Path:
    opt = config.getoption("golden_artifacts")
    return Path(opt) if opt else Path(config.rootpath) / "test-artifacts" / "goldens"


@pytest.fixture
def golden(request: pytest.FixtureRequest) -> GoldenChecker:
    """Compare images with goldens stored in ``goldens/`` beside the test file (see the module)."""
    config = request.config
    test_file = Path(str(request.node.path))
    safe = re.sub(r"[^\w.\-]", "_", request.node.name)
    return GoldenChecker(
        directory=test_file.parent / "goldens",
        artifacts=_artifacts_dir(config),
        update=bool(config.getoption("update_goldens")),
        test_name=safe,
        updated=config.stash.get(_UPDATED, None),
    )
