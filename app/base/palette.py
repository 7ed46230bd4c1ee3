"""The colours of the 3D view and the UI theme: the dark desk palette and the projector palette.

Presentation mode (key ``P``, View › Presentation mode, ``ikplay --present``) switches to
:data:`PROJECTOR`: a white background, dark links, saturated targets, a region fill and curves
that keep at least 3:1 contrast against the background, text at least 4.5:1 (WCAG's ratios,
:func:`contrast_ratio`), thicker lines. A projector washes out dark greys and thin lines; the
desk palette (:data:`DARK`) is what the app always had.
"""

from __future__ import annotations

from dataclasses import dataclass

RGB = tuple[float, float, float]
RGBA = tuple[float, float, float, float]


@dataclass(frozen=True)
class Palette:
    """Colours (sRGB, 0..1) of everything the 3D view draws, and the UI theme to use."""

    name: str
    background: RGB
    grid_minor: RGBA
    grid_major: RGBA
    link: RGBA
    joint: RGBA
    ball: RGBA
    sleeve: RGBA
    base: RGBA
    site: RGBA
    target: RGBA
    target_selected: RGBA
    target_unreachable: RGBA
    closest: RGBA
    com: RGBA
    region: RGBA
    """the reachable region's fill."""
    not_sampled: RGBA
    """cells the sampling never reached (neither reachable nor proven unreachable)."""
    outline: RGBA
    ellipsoid: RGBA
    ghost_limits: RGB
    ghosts: tuple[RGB, ...]
    """ghost colours in turn (other solutions)."""
    race: tuple[RGB, ...]
    """one colour per solver in a race (see :mod:`app.features.race`)."""
    ghost_alpha: float
    """< 1: translucent ghosts (drawn before the region's fill, which then tints them); 1: solid
    ghosts, drawn with depth like the figure (the projector's: a strong fill would wash
    translucent ones out)."""
    ghost_limits_alpha: float
    """the alpha of a ghost outside the joint limits (red and dashed as well)."""
    line_scale: float
    """every 3D line width is multiplied by this."""
    marker_scale: float
    """targets are drawn this much bigger (seen from the back of a room)."""
    ui_theme: str
    """``"dark"`` or ``"projector"`` (see :meth:`app.loop.frame_runner.FrameRunner.set_theme`)."""


DARK = Palette(
    name="dark",
    background=(0.118, 0.125, 0.141),
    grid_minor=(0.50, 0.53, 0.58, 0.30),
    grid_major=(0.60, 0.63, 0.68, 0.55),
    link=(0.86, 0.64, 0.38, 1.0),
    joint=(0.30, 0.34, 0.42, 1.0),
    ball=(0.42, 0.47, 0.58, 1.0),
    sleeve=(0.55, 0.58, 0.66, 1.0),
    base=(0.45, 0.48, 0.55, 1.0),
    site=(0.95, 0.92, 0.85, 1.0),
    target=(0.20, 0.85, 0.55, 1.0),
    target_selected=(0.35, 1.0, 0.70, 1.0),
    target_unreachable=(0.95, 0.25, 0.25, 1.0),
    closest=(1.0, 0.62, 0.12, 1.0),
    com=(0.85, 0.35, 0.95, 1.0),
    region=(0.30, 0.55, 0.95, 0.16),
    not_sampled=(0.75, 0.75, 0.75, 0.10),
    outline=(0.45, 0.70, 1.0, 0.85),
    ellipsoid=(1.0, 0.85, 0.3, 0.9),
    ghost_limits=(0.95, 0.22, 0.18),
    ghosts=(
        (0.35, 0.65, 1.0),
        (1.0, 0.45, 0.75),
        (0.55, 0.95, 0.45),
        (1.0, 0.85, 0.30),
        (0.70, 0.55, 1.0),
        (0.35, 0.95, 0.95),
    ),
    race=(
        (0.31, 0.61, 0.98),  # blue
        (1.00, 0.50, 0.18),  # orange
        (0.30, 0.83, 0.40),  # green
        (0.96, 0.30, 0.36),  # red
        (0.72, 0.52, 1.00),  # violet
        (0.95, 0.85, 0.25),  # yellow
        (0.25, 0.88, 0.90),  # cyan
        (1.00, 0.45, 0.80),  # pink
        (0.70, 0.70, 0.72),  # grey
        (0.62, 0.85, 0.20),  # lime
        (0.85, 0.62, 0.40),  # tan
        (0.45, 0.55, 1.00),  # indigo
    ),
    ghost_alpha=0.35,
    ghost_limits_alpha=0.2,
    line_scale=1.0,
    marker_scale=1.0,
    ui_theme="dark",
)

PROJECTOR = Palette(  # a mid-blue region (3.8:1 on white) under a near-black figure (3:1 on it)
    name="projector",
    background=(1.0, 1.0, 1.0),
    grid_minor=(0.45, 0.47, 0.52, 0.45),
    grid_major=(0.30, 0.32, 0.36, 0.75),
    link=(0.42, 0.20, 0.02, 1.0),
    joint=(0.08, 0.08, 0.10, 1.0),
    ball=(0.12, 0.13, 0.16, 1.0),
    sleeve=(0.20, 0.21, 0.25, 1.0),
    base=(0.15, 0.16, 0.19, 1.0),
    site=(0.0, 0.0, 0.0, 1.0),
    target=(0.0, 0.30, 0.08, 1.0),
    target_selected=(0.0, 0.22, 0.05, 1.0),
    target_unreachable=(0.62, 0.0, 0.0, 1.0),
    closest=(0.55, 0.25, 0.0, 1.0),
    com=(0.40, 0.0, 0.50, 1.0),
    region=(0.30, 0.46, 0.76, 0.9),
    not_sampled=(0.55, 0.55, 0.55, 0.6),
    outline=(0.0, 0.10, 0.40, 1.0),
    ellipsoid=(0.50, 0.30, 0.0, 1.0),
    ghost_limits=(0.62, 0.0, 0.0),
    ghosts=(  # dark enough for 3:1 on the region's fill as well as on white
        (0.55, 0.0, 0.05),
        (0.0, 0.33, 0.08),
        (0.33, 0.0, 0.55),
        (0.45, 0.22, 0.0),
        (0.0, 0.28, 0.30),
        (0.0, 0.0, 0.45),
    ),
    race=(  # every one at least 3:1 against white (tests/app/test_presentation.py)
        (0.0, 0.20, 0.60),
        (0.62, 0.25, 0.0),
        (0.0, 0.38, 0.10),
        (0.65, 0.0, 0.10),
        (0.35, 0.10, 0.60),
        (0.42, 0.32, 0.0),
        (0.0, 0.35, 0.38),
        (0.60, 0.0, 0.40),
        (0.25, 0.25, 0.28),
        (0.22, 0.36, 0.0),
        (0.40, 0.22, 0.08),
        (0.12, 0.16, 0.50),
    ),
    ghost_alpha=1.0,
    ghost_limits_alpha=1.0,
    line_scale=2.0,
    marker_scale=1.6,
    ui_theme="projector",
)


def palette_for(present: bool) -> Palette:
    """The projector palette in presentation mode, else the desk palette."""
    return PROJECTOR if present else DARK


def relative_luminance(rgb: RGB | tuple[float, ...]) -> float:
    """WCAG 2 relative luminance of an sRGB colour (components 0..1)."""

    def lin(c: float) -> float:
        return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4

    r, g, b = (lin(float(c)) for c in rgb[:3])
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


def contrast_ratio(a: RGB | tuple[float, ...], b: RGB | tuple[float, ...]) -> float:
    """WCAG 2 contrast ratio (1..21) between two sRGB colours: (L1 + 0.05) / (L2 + 0.05)."""
    la, lb = relative_luminance(a), relative_luminance(b)
    hi, lo = max(la, lb), min(la, lb)
    return (hi + 0.05) / (lo + 0.05)
