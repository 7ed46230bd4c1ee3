"""The golden-image comparison and its pytest fixture (run in a pytest subprocess via pytester)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageDraw

from app.testing.golden import DEFAULT_MAX_FRACTION, DEFAULT_TOLERANCE, compare_images, diff_image


def scene_image(shift: int = 0, noise: int = 0, w: int = 200, h: int = 120) -> np.ndarray:
    """A viewer-like picture: thin lines, a filled panel, some text; optionally shifted right
    by ``shift`` pixels and with ±``noise`` per-channel noise."""
    im = Image.new("RGB", (w, h), (30, 32, 36))
    d = ImageDraw.Draw(im)
    d.rectangle((5 + shift, 5, 60 + shift, 110), fill=(50, 55, 65))
    for k in range(6):
        d.line((70 + shift, 10 + 15 * k, 190 + shift, 60 + 8 * k), fill=(200, 170, 90), width=1)
    d.text((10 + shift, 20), "solver: dls\nerror 1e-6", fill=(230, 230, 230))
    a = np.asarray(im).astype(np.int16)
    if noise:
        a = a + np.random.default_rng(1).integers(-noise, noise + 1, a.shape)
    return np.clip(a, 0, 255).astype(np.uint8)


def test_identical_and_noisy_images_match() -> None:
    base = scene_image()
    assert compare_images(base, base).ok
    r = compare_images(scene_image(noise=3), base)
    assert r.ok and r.max_delta == 3 and r.differing == 0


def test_a_one_pixel_shift_is_beyond_the_default_tolerance() -> None:
    r = compare_images(scene_image(shift=1), scene_image())
    assert not r.ok
    assert r.fraction > 10 * DEFAULT_MAX_FRACTION  # a shift changes every edge, not a few pixels
    assert "differ by more than" in r.summary()
    # ... and within a looser tolerance it passes
    assert compare_images(scene_image(shift=1), scene_image(), max_fraction=0.2).ok
    assert compare_images(scene_image(shift=1), scene_image(), tolerance=255).ok


def test_size_mismatch_fails_and_bad_arguments_are_refused() -> None:
    assert not compare_images(scene_image(w=100), scene_image()).ok
    with pytest.raises(ValueError, match="tolerance"):
        compare_images(scene_image(), scene_image(), tolerance=300)
    assert DEFAULT_TOLERANCE == 8


def test_the_diff_image_highlights_the_changed_pixels() -> None:
    a, b = scene_image(shift=1), scene_image()
    r = compare_images(a, b)
    d = diff_image(a, b, r)
    assert d.shape == a.shape
    red = (d[:, :, 0] >= 140) & (d[:, :, 1] <= 30)
    assert np.array_equal(red, r.mask)


# ---------------------------------------------------------------------------- the pytest fixture

INNER_TEST = """
import numpy as np
from PIL import Image, ImageDraw

SHIFT = {shift}

def picture():
    im = Image.new("RGB", (160, 100), (30, 32, 36))
    d = ImageDraw.Draw(im)
    d.rectangle((5 + SHIFT, 5, 50 + SHIFT, 90), fill=(50, 55, 65))
    d.line((60 + SHIFT, 10, 150 + SHIFT, 80), fill=(200, 170, 90), width=1)
    d.text((8 + SHIFT, 20), "goldens", fill=(230, 230, 230))
    return np.asarray(im)

def test_view(golden):
    golden.check(picture(), "view"{extra})
"""


def _write(pytester: pytest.Pytester, shift: int = 0, extra: str = "") -> None:
    pytester.makepyfile(test_inner=INNER_TEST.format(shift=shift, extra=extra))


@pytest.fixture(autouse=True)
def _lean_inner_pytest(monkeypatch: pytest.MonkeyPatch) -> None:
    # the inner pytest loads only the plugin under test (hypothesis' plugin alone costs ~1 s)
    monkeypatch.setenv("PYTEST_DISABLE_PLUGIN_AUTOLOAD", "1")


def _run(pytester: pytest.Pytester, *args: str) -> pytest.RunResult:
    return pytester.runpytest_subprocess("-p", "app.testing.pytest_plugin", "-q", *args)


def test_fixture_workflow_missing_update_pass_fail_diff(pytester: pytest.Pytester) -> None:
    golden = pytester.path / "goldens" / "view.png"
    arts = pytester.path / "test-artifacts" / "goldens"
    _write(pytester)
    # 1. no golden yet: fails, says how to create it, writes the actual image
    r = _run(pytester)
    r.assert_outcomes(failed=1)
    r.stdout.fnmatch_lines(["*no golden image*--update-goldens*"])
    assert (arts / "view.actual.png").is_file() and not golden.exists()
    # 2. --update-goldens creates it and passes
    r = _run(pytester, "--update-goldens")
    r.assert_outcomes(passed=1)
    r.stdout.fnmatch_lines(["*golden images written (1)*", "created *view.png"])
    first = golden.read_bytes()
    # 3. same picture: passes; the golden is untouched
    _run(pytester).assert_outcomes(passed=1)
    # 4. shifted by one pixel: fails, names the folder, writes actual / expected / diff
    _write(pytester, shift=1)
    r = _run(pytester)
    r.assert_outcomes(failed=1)
    r.stdout.fnmatch_lines(["*differs from its golden*", f"*written to {arts}/*view.diff.png*"])
    diff = np.asarray(Image.open(arts / "view.diff.png"))
    assert ((diff[:, :, 0] >= 140) & (diff[:, :, 1] <= 30)).sum() > 20
    assert np.array_equal(np.asarray(Image.open(arts / "view.expected.png")), np.asarray(Image.open(golden)))
    # 5. ... within a looser tolerance it passes
    _write(pytester, shift=1, extra=", max_fraction=0.3")
    _run(pytester).assert_outcomes(passed=1)
    # 6. --update-goldens rewrites the golden with the shifted picture; then it passes as is
    _write(pytester, shift=1)
    r = _run(pytester, "--update-goldens")
    r.assert_outcomes(passed=1)
    r.stdout.fnmatch_lines(["updated *view.png*"])
    assert golden.read_bytes() != first
    _run(pytester).assert_outcomes(passed=1)


def test_artifact_folder_option(pytester: pytest.Pytester) -> None:
    _write(pytester)
    _run(pytester, "--update-goldens").assert_outcomes(passed=1)
    _write(pytester, shift=2)
    r = _run(pytester, "--golden-artifacts", "my-arts")
    r.assert_outcomes(failed=1)
    assert (pytester.path / "my-arts" / "view.diff.png").is_file()
