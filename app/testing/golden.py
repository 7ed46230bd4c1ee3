"""Golden-image comparison: the check behind the ``golden`` pytest fixture (no pytest needed here).

The criterion
-------------
Two images of the same size match when at most ``max_fraction`` of their pixels differ by more
than ``tolerance`` in some channel:

* ``tolerance`` (default :data:`DEFAULT_TOLERANCE` = 8 of 255) — the largest per-channel
  difference that still counts as the same pixel. It absorbs the ±1–3 differences of
  anti-aliased edges and text between Mesa versions / drivers, not a moved or recoloured object.
* ``max_fraction`` (default :data:`DEFAULT_MAX_FRACTION` = 0.0005, i.e. 0.05 %, 128 pixels of a
  640×400 image) — how many pixels may differ beyond that. A 1-pixel shift of a viewer
  screenshot changes every edge of every panel, glyph and link: several per cent of the pixels.

Size mismatches always fail. Images are compared as 8-bit RGB (alpha dropped).

On a mismatch :func:`write_diff_artifacts` writes the actual image, the expected one and a
highlighted diff (the expected image dimmed to grey, pixels beyond tolerance in red, scaled by
how far off they are) next to each other, and the failure message names the folder.

Why not pytest-regressions' ``image_regression``: it judges an image by one number, the mean
absolute difference over all pixels ("Manhattan distance" in %). A 1-pixel shift of thin lines
and text changes few pixels a lot, so its mean stays tiny and passes at any threshold loose
enough to absorb driver noise spread over the whole picture; it has no per-pixel tolerance, no
count of differing pixels and no diff image, its obtained files go to a temporary copy of the
data folder, and a regeneration run fails the test. The workflow around the comparison (goldens
beside the tests, ``.obtained`` files, an option to rewrite) follows its conventions.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "DEFAULT_MAX_FRACTION",
    "DEFAULT_TOLERANCE",
    "GoldenMismatchError",
    "ImageDiff",
    "as_rgb",
    "compare_images",
    "diff_image",
    "load_png",
    "save_png",
    "write_diff_artifacts",
]

DEFAULT_TOLERANCE = 8
"""Per-channel difference (0..255) below or at which a pixel counts as unchanged."""

DEFAULT_MAX_FRACTION = 0.0005
"""Fraction of pixels (0..1) that may differ beyond the tolerance."""

Image8 = NDArray[np.uint8]


class GoldenMismatchError(AssertionError):
    """An image does not match its golden; the message gives the numbers and the artifact folder."""


def as_rgb(image: Any) -> Image8:
    """(H, W, 3) uint8 from an array (H, W[, 3|4]), a PIL image, PNG bytes or a path."""
    from PIL import Image

    if isinstance(image, (str, os.PathLike)):
        return load_png(image)
    if isinstance(image, (bytes, bytearray)):
        with Image.open(io.BytesIO(image)) as im:
            return np.asarray(im.convert("RGB")).copy()
    if isinstance(image, Image.Image):
        return np.asarray(image.convert("RGB")).copy()
    a = np.asarray(image)
    if a.dtype != np.uint8:
        if np.issubdtype(a.dtype, np.floating) and a.size and float(np.nanmax(a)) <= 1.0:
            a = np.round(np.clip(a, 0, 1) * 255)
        a = np.clip(a, 0, 255).astype(np.uint8)
    if a.ndim == 2:
        a = np.repeat(a[:, :, None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"expected an image of shape (H, W), (H, W, 3) or (H, W, 4), got {a.shape}")
    return np.ascontiguousarray(a[:, :, :3])


def load_png(path: str | os.PathLike[str]) -> Image8:
    """Read an image file as (H, W, 3) uint8."""
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB")).copy()


def save_png(image: Any, path: str | os.PathLike[str]) -> Path:
    """Write an image as PNG (parents created); returns the path."""
    from PIL import Image

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(as_rgb(image)).save(p, format="PNG", optimize=True)
    return p


@dataclass(frozen=True)
class ImageDiff:
    """The outcome of :func:`compare_images`."""

    same_size: bool
    differing: int
    """pixels whose largest channel difference exceeds the tolerance."""
    total: int
    max_delta: int
    """largest channel difference anywhere (0..255)."""
    tolerance: int
    max_fraction: float
    mask: NDArray[np.bool_] | None
    """(H, W) True where a pixel differs beyond tolerance (None when sizes differ)."""
    delta: Image8 | None = None
    """(H, W) largest channel difference per pixel."""

    @property
    def fraction(self) -> float:
        """differing / total (1.0 when the sizes differ)."""
        return self.differing / self.total if self.same_size and self.total else 1.0

    @property
    def ok(self) -> bool:
        """True when the images match under the criterion."""
        return self.same_size and self.fraction <= self.max_fraction

    def summary(self) -> str:
        """One line with the numbers."""
        if not self.same_size:
            return "image sizes differ"
        return (
            f"{self.differing} of {self.total} pixels ({100 * self.fraction:.3f} %) differ by more than "
            f"{self.tolerance}/255 (allowed: {100 * self.max_fraction:.3f} %); largest difference "
            f"{self.max_delta}/255"
        )


def compare_images(
    actual: Any,
    expected: Any,
    *,
    tolerance: int = DEFAULT_TOLERANCE,
    max_fraction: float = DEFAULT_MAX_FRACTION,
) -> ImageDiff:
    """Compare two images under the per-pixel tolerance / max-differing-fraction criterion."""
    if not 0 <= int(tolerance) <= 255:
        raise ValueError(f"tolerance must be in 0..255, got {tolerance}")
    if not 0.0 <= float(max_fraction) <= 1.0:
        raise ValueError(f"max_fraction must be in [0, 1], got {max_fraction}")
    a, b = as_rgb(actual), as_rgb(expected)
    if a.shape != b.shape:
        return ImageDiff(
            False, a.shape[0] * a.shape[1], a.shape[0] * a.shape[1], 255, tolerance, max_fraction, None
        )
    delta = np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=2).astype(np.uint8)
    mask = delta > tolerance
    return ImageDiff(
        True,
        int(mask.sum()),
        int(mask.size),
        int(delta.max(initial=0)),
        int(tolerance),
        float(max_fraction),
        mask,
        delta,
    )


def diff_image(actual: Any, expected: Any, result: ImageDiff | None = None) -> Image8:
    """A highlighted diff: the expected image greyed and dimmed, differing pixels in red
    (brighter = larger difference), pixels within tolerance but not equal in faint yellow."""
    a, b = as_rgb(actual), as_rgb(expected)
    if a.shape != b.shape:
        h, w = max(a.shape[0], b.shape[0]), max(a.shape[1], b.shape[1])
        out = np.zeros((h, w, 3), np.uint8)
        out[: b.shape[0], : b.shape[1]] = b // 3
        out[: a.shape[0], : a.shape[1], 0] = 255
        return out
    r = result if result is not None and result.mask is not None else compare_images(a, b)
    assert r.mask is not None and r.delta is not None
    grey = (b.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)) * 0.35
    out = np.repeat(grey[:, :, None], 3, axis=2)
    faint = (r.delta > 0) & ~r.mask
    out[faint] = (110.0, 100.0, 30.0)
    strength = 140.0 + 115.0 * (r.delta[r.mask].astype(np.float32) / 255.0)
    out[r.mask] = np.stack([strength, np.full_like(strength, 20.0), np.full_like(strength, 20.0)], axis=1)
    return np.clip(out, 0, 255).astype(np.uint8)


def write_diff_artifacts(
    actual: Any,
    expected: Any | None,
    folder: str | os.PathLike[str],
    name: str,
    result: ImageDiff | None = None,
) -> dict[str, Path]:
    """Write ``NAME.actual.png``, ``NAME.expected.png`` and ``NAME.diff.png`` into ``folder``."""
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    out = {"actual": save_png(actual, d / f"{name}.actual.png")}
    if expected is not None:
        out["expected"] = save_png(expected, d / f"{name}.expected.png")
        out["diff"] = save_png(diff_image(actual, expected, result), d / f"{name}.diff.png")
    return out
