"""Input events: JSON round trip, key-name tables, and the frame runner's input pacing."""

import json

import glfw
import pytest
from imgui_bundle import imgui

from app.base.events import (
    GLFW_KEY_TO_NAME,
    KEY_NAMES,
    Char,
    EventError,
    Key,
    MouseButton,
    MouseMove,
    MouseWheel,
    Resize,
    event_from_dict,
    events_from_list,
    events_to_list,
    imgui_key,
)
from app.loop.frame_runner import _split_batch

ALL = [
    MouseMove(10.5, 20.0),
    MouseButton(1, True),
    MouseWheel(0.0, -2.5),
    Key("left_ctrl", True),
    Char("é"),
    Resize(640, 480),
]


def test_json_round_trip() -> None:
    text = json.dumps(events_to_list(ALL))
    assert events_from_list(json.loads(text)) == ALL
    for e in ALL:
        assert event_from_dict(e.to_dict()) == e
        assert type(e).from_dict(e.to_dict()) == e


def test_bad_events_are_typed_errors() -> None:
    with pytest.raises(EventError, match="valid names"):
        Key("ctrl", True)
    with pytest.raises(EventError, match="type"):
        event_from_dict({"x": 1})
    with pytest.raises(EventError, match="lacks field"):
        event_from_dict({"type": "mouse_move", "x": 1})
    with pytest.raises(EventError, match="0=left"):
        MouseButton(7, True)


def test_key_tables_match_glfw_and_imgui() -> None:
    for required in (
        "a",
        "z",
        "f1",
        "f12",
        "escape",
        "left_ctrl",
        "left_shift",
        "space",
        "delete",
        "0",
        "left",
        "enter",
    ):
        assert required in KEY_NAMES
    for code, name in GLFW_KEY_TO_NAME.items():
        glfw_attr = {
            "left_ctrl": "LEFT_CONTROL",
            "right_ctrl": "RIGHT_CONTROL",
            "left": "LEFT",
            "right": "RIGHT",
        }.get(name, name.upper())
        assert getattr(glfw, f"KEY_{glfw_attr}") == code, name
    assert imgui_key("a") == imgui.Key.a
    assert imgui_key("left_ctrl") == imgui.Key.left_ctrl
    assert imgui_key("0") == imgui.Key._0
    assert imgui_key("kp_enter") == imgui.Key.keypad_enter
    assert len({int(imgui_key(n)) for n in KEY_NAMES}) == len(KEY_NAMES)


def test_input_pacing_splits_conflicting_events() -> None:
    from collections import deque

    q = deque(
        [MouseMove(1, 1), MouseMove(2, 2), MouseButton(0, True), MouseButton(0, False), MouseMove(3, 3)]
    )
    assert _split_batch(q) == [MouseMove(1, 1), MouseMove(2, 2), MouseButton(0, True)]
    assert _split_batch(q) == [MouseButton(0, False)]
    assert _split_batch(q) == [MouseMove(3, 3)]
    assert not q
    q = deque([Key("a", True), Key("b", True), Key("a", False), Char("x")])
    assert _split_batch(q) == [Key("a", True), Key("b", True)]
    assert _split_batch(q) == [Key("a", False)]
    assert _split_batch(q) == [Char("x")]
