"""Animated GIFs of the app's frames: ``ikplay replay --gif`` and File › Export clip."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


class GifWriter:
    """Collects frames and writes an animated GIF with Pillow: small, frame-timed, no stall.

    * One palette for the whole clip, made from the first kept frame (median cut, 256 colours;
      the scene's background, panels, figure and target are all in it), every frame mapped to
      it without dithering. With one palette Pillow writes each frame as the rectangle that
      changed since the previous one, so a drag costs about its moving part per frame (a
      palette per frame made every pixel change: 5.5 MB for 108 frames of a 2-link drag).
    * Frame times follow the recording, within [``MIN_FRAME_MS``, ``MAX_FRAME_MS``]: browsers
      clamp shorter delays, and a long gap (the first frame's dt is the app's start-up; a
      pause) would stall the clip. The first frame shows for one nominal frame time.
    """

    MIN_FRAME_MS = 20
    MAX_FRAME_MS = 1000
    UNCHANGED = 255
    """palette index of "same as the previous frame" (transparent; the palette has 255 colours)."""

    def __init__(self, every: int = 1, scale: float = 1.0) -> None:
        self.every = max(int(every), 1)
        self.scale = float(scale)
        self.frames: list[Any] = []
        self.durations: list[float] = []
        self._palette: Any = None

    def add(self, pixels: np.ndarray, dt: float, index: int) -> None:
        """Add a frame (every ``every``-th one is kept; the others lengthen the kept frame's
        display time)."""
        from PIL import Image

        if self.frames:  # the last kept frame shows until this one
            self.durations[-1] += dt * 1000.0
        if index % self.every:
            return
        img = Image.fromarray(pixels)
        if self.scale != 1.0:
            img = img.resize(
                (max(1, round(img.width * self.scale)), max(1, round(img.height * self.scale))),
                Image.Resampling.LANCZOS,
            )
        img = img.convert("RGB")
        if self._palette is None:  # the first frame's own dt (the app's start-up) is not shown
            self._palette = img.quantize(
                colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE
            )
            self.frames.append(self._palette)
        else:
            self.frames.append(img.quantize(palette=self._palette, dither=Image.Dither.NONE))
        self.durations.append(0.0)

    def frame_durations_ms(self) -> list[int]:
        """Each kept frame's display time (ms), clamped as the class docstring says (the last
        one gets one more 60 Hz frame: the time of the frame that nothing follows).

        GIF stores delays in 10 ms steps: each delay is rounded to one with the rounding error
        carried to the next, so the clip's length stays the recording's (30 fps frames of
        33.3 ms alternate 30 and 40 ms instead of all becoming 30)."""
        out = [*self.durations[:-1], self.durations[-1] + 1000.0 / 60.0] if self.durations else []
        steps, carry = [], 0.0
        for d in out:
            want = min(max(d, self.MIN_FRAME_MS), self.MAX_FRAME_MS) + carry
            step = max(self.MIN_FRAME_MS, 10 * round(want / 10))
            carry = want - step
            steps.append(step)
        return steps

    def save(self, path: Path) -> Path:
        """Write the GIF (loops forever)."""
        if not self.frames:
            raise ValueError("no frames to write to the GIF")
        path.parent.mkdir(parents=True, exist_ok=True)
        first, rest = self.frames[0], self.frames[1:]
        first.save(
            path,
            save_all=True,
            append_images=rest,
            duration=self.frame_durations_ms(),
            loop=0,
            optimize=True,
        )
        return path
