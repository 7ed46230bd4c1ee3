"""Argument forms the subcommands share: ``--size WxH``, ``--ui-scale``, a lesson's ``--step``."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from app.features.lesson import Lesson


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` → (1280, 720); raises ValueError with the expected form."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"size must look like 1280x720, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise ValueError(f"size {w}x{h} out of range (16..8192 per side)")
    return w, h


def parse_ui_scale(text: str) -> float | None:
    """``"auto"`` → None (the screen's content scale), else a number in [0.25, 8]."""
    if text.strip().lower() == "auto":
        return None
    try:
        s = float(text)
    except ValueError:
        raise ValueError(f"UI scale must be 'auto' or a number such as 1.5, got {text!r}") from None
    if not (math.isfinite(s) and 0.25 <= s <= 8.0):
        raise ValueError(f"UI scale {text} out of range (0.25..8)")
    return s


def parse_step(lesson: Lesson, text: str | None) -> int:
    """``--step``: a 1-based number or a step id → the 0-based index (UnknownNameError lists
    the ids)."""
    if text is None:
        return 0
    if text.isdigit():
        k = int(text) - 1
        if not 0 <= k < len(lesson.steps):
            from ikcore.errors import InputError

            raise InputError(f"--step {text}: the lesson has steps 1..{len(lesson.steps)}")
        return k
    return lesson.index_of(text)
