"""Input events, independent of any window system.

Every host (glfw window, headless EGL, a replayed recording) turns its input into these
frozen dataclasses; the frame code consumes them and never talks to a window.

Conventions
-----------
* Positions are in **framebuffer pixels**, origin at the **top-left** corner, x to the right,
  y downwards (the same convention Dear ImGui uses). A host on a HiDPI screen converts window
  coordinates to framebuffer pixels before emitting events (the glfw host:
  :func:`app.hosts.window.window_to_framebuffer`; on a Retina display a cursor at window
  (100, 50) is the event ``MouseMove(200, 100)``). How big the UI is drawn is not part of the
  events: it is the frame runner's UI scale (see "Units and HiDPI" in :mod:`app.loop.frame_runner`),
  so a recorded session replays in the same pixels at the same framebuffer size and UI scale.
* Mouse buttons: ``0`` = left, ``1`` = right, ``2`` = middle (ImGui's numbering).
* Wheel: ``dy > 0`` is scrolling up / away from the user, ``dx > 0`` is scrolling right, in
  "notches" (one wheel click is 1.0; touch pads send fractions).
* Keys are named by lower-case strings (``"a"``, ``"0"``, ``"f1"``, ``"escape"``,
  ``"left_ctrl"``, ``"left_shift"``, ``"space"``, ``"delete"``, ``"left"`` (arrow), ...); see
  :data:`KEY_NAMES`. Modifiers are ordinary key events (``"left_ctrl"`` pressed/released).
* Text input arrives separately as :class:`Char` events (already composed UTF-8 text).

Every event has ``to_dict()`` (JSON-able) and ``from_dict()``; :func:`event_from_dict` dispatches
on the ``"type"`` field, so a session can be recorded as a JSON list and replayed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from types import MappingProxyType
from typing import Any, ClassVar


class EventError(ValueError):
    """An event (or its dict form) is malformed; the message names the field and the fix."""


@dataclass(frozen=True)
class MouseMove:
    """The cursor moved to ``(x, y)`` framebuffer pixels (origin top-left)."""

    x: float
    y: float
    TYPE: ClassVar[str] = "mouse_move"

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form: ``{"type": "mouse_move", "x": ..., "y": ...}``."""
        return {"type": self.TYPE, **asdict(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> MouseMove:
        """Inverse of :meth:`to_dict`."""
        return cls(x=float(d["x"]), y=float(d["y"]))


@dataclass(frozen=True)
class MouseButton:
    """A mouse button changed state. ``button``: 0 = left, 1 = right, 2 = middle."""

    button: int
    pressed: bool
    TYPE: ClassVar[str] = "mouse_button"

    def __post_init__(self) -> None:
        if not 0 <= int(self.button) <= 4:
            raise EventError(
                f"MouseButton.button must be 0..4 (0=left 1=right 2=middle), got {self.button!r}"
            )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"type": self.TYPE, **asdict(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> MouseButton:
        """Inverse of :meth:`to_dict`."""
        return cls(button=int(d["button"]), pressed=bool(d["pressed"]))


@dataclass(frozen=True)
class MouseWheel:
    """Wheel scrolled by ``(dx, dy)`` notches; ``dy > 0`` = up / away from the user."""

    dx: float
    dy: float
    TYPE: ClassVar[str] = "mouse_wheel"

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"type": self.TYPE, **asdict(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> MouseWheel:
        """Inverse of :meth:`to_dict`."""
        return cls(dx=float(d["dx"]), dy=float(d["dy"]))


@dataclass(frozen=True)
class Key:
    """A key changed state. ``key`` is one of :data:`KEY_NAMES` (e.g. ``"a"``, ``"left_ctrl"``)."""

    key: str
    pressed: bool
    TYPE: ClassVar[str] = "key"

    def __post_init__(self) -> None:
        if self.key not in _KEY_TABLE:
            raise EventError(f"unknown key name {self.key!r}; valid names: {', '.join(sorted(_KEY_TABLE))}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"type": self.TYPE, **asdict(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Key:
        """Inverse of :meth:`to_dict`."""
        return cls(key=str(d["key"]), pressed=bool(d["pressed"]))


@dataclass(frozen=True)
class Char:
    """Text typed by the user (UTF-8 string, usually a single character)."""

    text: str
    TYPE: ClassVar[str] = "char"

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"type": self.TYPE, **asdict(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Char:
        """Inverse of :meth:`to_dict`."""
        return cls(text=str(d["text"]))


@dataclass(frozen=True)
class Resize:
    """The framebuffer was resized to ``width x height`` pixels (informational for the app)."""

    width: int
    height: int
    TYPE: ClassVar[str] = "resize"

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"type": self.TYPE, **asdict(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Resize:
        """Inverse of :meth:`to_dict`."""
        return cls(width=int(d["width"]), height=int(d["height"]))


Event = MouseMove | MouseButton | MouseWheel | Key | Char | Resize
"""Any input event."""

MOUSE_EVENTS = (MouseMove, MouseButton, MouseWheel)
"""Event classes that ImGui may capture with ``io.want_capture_mouse``."""

KEYBOARD_EVENTS = (Key, Char)
"""Event classes that ImGui may capture with ``io.want_capture_keyboard``."""

_EVENT_TYPES: Mapping[str, type] = MappingProxyType(
    {c.TYPE: c for c in (MouseMove, MouseButton, MouseWheel, Key, Char, Resize)}
)


def event_from_dict(d: Mapping[str, Any]) -> Event:
    """Rebuild an event from its :meth:`to_dict` form (dispatches on ``d["type"]``)."""
    try:
        cls = _EVENT_TYPES[d["type"]]
    except KeyError:
        raise EventError(f"event dict needs a 'type' in {sorted(_EVENT_TYPES)}, got {dict(d)!r}") from None
    try:
        return cls.from_dict(d)
    except KeyError as exc:
        raise EventError(f"event dict of type {d['type']!r} lacks field {exc}: {dict(d)!r}") from None


def events_to_list(events: list[Event] | tuple[Event, ...]) -> list[dict[str, Any]]:
    """JSON-able list of events (for recording a session)."""
    return [e.to_dict() for e in events]


def events_from_list(items: list[Mapping[str, Any]]) -> list[Event]:
    """Inverse of :func:`events_to_list`."""
    return [event_from_dict(d) for d in items]


# --------------------------------------------------------------------------------------------
# Key names. Each entry: name -> (glfw key code, imgui.Key attribute name).
# glfw codes are the stable constants of GLFW 3's glfw3.h (checked against the glfw module in
# tests), so this module needs neither glfw nor imgui at import time.


def _build_key_table() -> dict[str, tuple[int, str]]:
    t: dict[str, tuple[int, str]] = {}
    for i, ch in enumerate("abcdefghijklmnopqrstuvwxyz"):
        t[ch] = (65 + i, ch)
    for i in range(10):
        t[str(i)] = (48 + i, f"_{i}")
        t[f"kp_{i}"] = (320 + i, f"keypad{i}")
    for i in range(1, 13):
        t[f"f{i}"] = (289 + i, f"f{i}")
    t.update(
        {
            "space": (32, "space"),
            "apostrophe": (39, "apostrophe"),
            "comma": (44, "comma"),
            "minus": (45, "minus"),
            "period": (46, "period"),
            "slash": (47, "slash"),
            "semicolon": (59, "semicolon"),
            "equal": (61, "equal"),
            "left_bracket": (91, "left_bracket"),
            "backslash": (92, "backslash"),
            "right_bracket": (93, "right_bracket"),
            "grave_accent": (96, "grave_accent"),
            "escape": (256, "escape"),
            "enter": (257, "enter"),
            "tab": (258, "tab"),
            "backspace": (259, "backspace"),
            "insert": (260, "insert"),
            "delete": (261, "delete"),
            "right": (262, "right_arrow"),
            "left": (263, "left_arrow"),
            "down": (264, "down_arrow"),
            "up": (265, "up_arrow"),
            "page_up": (266, "page_up"),
            "page_down": (267, "page_down"),
            "home": (268, "home"),
            "end": (269, "end"),
            "kp_decimal": (330, "keypad_decimal"),
            "kp_divide": (331, "keypad_divide"),
            "kp_multiply": (332, "keypad_multiply"),
            "kp_subtract": (333, "keypad_subtract"),
            "kp_add": (334, "keypad_add"),
            "kp_enter": (335, "keypad_enter"),
            "kp_equal": (336, "keypad_equal"),
            "left_shift": (340, "left_shift"),
            "left_ctrl": (341, "left_ctrl"),
            "left_alt": (342, "left_alt"),
            "left_super": (343, "left_super"),
            "right_shift": (344, "right_shift"),
            "right_ctrl": (345, "right_ctrl"),
            "right_alt": (346, "right_alt"),
            "right_super": (347, "right_super"),
            "menu": (348, "menu"),
        }
    )
    return t


_KEY_TABLE: Mapping[str, tuple[int, str]] = MappingProxyType(_build_key_table())

KEY_NAMES: frozenset[str] = frozenset(_KEY_TABLE)
"""All valid :class:`Key` names."""

GLFW_KEY_TO_NAME: Mapping[int, str] = MappingProxyType({code: name for name, (code, _) in _KEY_TABLE.items()})
"""glfw key code (``glfw.KEY_*``) -> key name. Codes not listed are ignored by the window host."""

MODIFIER_KEYS: Mapping[str, str] = MappingProxyType(
    {
        "left_ctrl": "mod_ctrl",
        "right_ctrl": "mod_ctrl",
        "left_shift": "mod_shift",
        "right_shift": "mod_shift",
        "left_alt": "mod_alt",
        "right_alt": "mod_alt",
        "left_super": "mod_super",
        "right_super": "mod_super",
    }
)
"""Key name -> ``imgui.Key`` modifier attribute it drives (ImGui wants both kinds of event)."""


def glfw_key_to_name(code: int) -> str | None:
    """Key name for a glfw key code, or ``None`` if the key is not supported."""
    return GLFW_KEY_TO_NAME.get(code)


def imgui_key(name: str) -> Any:
    """The ``imgui.Key`` value for a key name (imports imgui lazily).

    Raises :class:`EventError` listing the valid names if ``name`` is unknown.
    """
    try:
        attr = _KEY_TABLE[name][1]
    except KeyError:
        raise EventError(f"unknown key name {name!r}; valid names: {', '.join(sorted(_KEY_TABLE))}") from None
    from imgui_bundle import imgui

    return getattr(imgui.Key, attr)
