"""File › Robots: the robot gallery window (state -> actions).

Every robot of :mod:`ikcore.robots` in a scrolling table — thumbnail (rendered on first use by
:class:`app.view.thumbnails.ThumbnailBook`, cached per user), name and maker, kind, degrees of freedom,
licence — and, for the selected robot, its end effectors and licence text. **Open** (or a
double click on the row) opens the robot set up for IK, through the same action as a preset
(:class:`app.base.actions.LoadPreset` with ``example-robot-data:NAME``). Without the robots extra the
window says so and names the install command; nothing else is shown.
"""

from __future__ import annotations

from imgui_bundle import imgui

from app.base import actions as A
from app.ui.scale import ui_scale

WINDOW_SIZE = (760.0, 560.0)
"""the window's first size at UI scale 1 (pixels)."""


def robots_window(scratch: object) -> list[A.Action]:
    """The gallery window while ``scratch.show_robots``; returns the actions it asks for."""
    out: list[A.Action] = []
    if not getattr(scratch, "show_robots", False):
        return out
    from ikcore.robots import INSTALL_HINT, data_dir, licence

    s = ui_scale()
    imgui.set_next_window_size(
        imgui.ImVec2(WINDOW_SIZE[0] * s, WINDOW_SIZE[1] * s), imgui.Cond_.first_use_ever
    )
    expanded, opened = imgui.begin("Robots (example-robot-data)", True)
    if not opened:
        scratch.show_robots = False
    if not expanded:
        imgui.end()
        return out
    if data_dir() is None:
        imgui.text_wrapped("The robot gallery is not installed. Install it with:")
        imgui.text(INSTALL_HINT)
        imgui.end()
        return out
    from ikcore.robots import list_robots

    robots = list_robots()
    thumbs: dict = scratch.robot_thumbs
    info: dict = scratch.robot_info  # DOF and end effectors, filled in with the thumbnails
    missing = sum(1 for r in robots if r.name not in thumbs)
    imgui.text(
        f"{len(robots)} robots. Double-click one (or Open) to set it up for IK."
        + (f"  Rendering thumbnails: {len(robots) - missing} of {len(robots)}" if missing else "")
    )
    sel = scratch.robot_selected
    detail_h = 130.0 * s
    flags = imgui.TableFlags_.row_bg | imgui.TableFlags_.borders_inner_h | imgui.TableFlags_.scroll_y
    from app.view.thumbnails import THUMB_SIZE

    tw, th = THUMB_SIZE[0] * 0.5 * s, THUMB_SIZE[1] * 0.5 * s
    if imgui.begin_table("robots", 5, flags, imgui.ImVec2(0.0, -detail_h)):
        imgui.table_setup_column("picture", imgui.TableColumnFlags_.width_fixed, tw)
        imgui.table_setup_column("robot", imgui.TableColumnFlags_.width_stretch)
        imgui.table_setup_column("DOF", imgui.TableColumnFlags_.width_fixed, 60.0 * s)
        imgui.table_setup_column("licence", imgui.TableColumnFlags_.width_fixed, 130.0 * s)
        imgui.table_setup_column("", imgui.TableColumnFlags_.width_fixed, 60.0 * s)
        imgui.table_headers_row()
        for r in robots:
            name, title, kind = r.name, r.title, r.kind
            dof = info[name][0] if name in info else "..."
            imgui.table_next_row(0, th)
            imgui.table_next_column()
            t = thumbs.get(name)
            if t:
                imgui.image(imgui.ImTextureRef(t[0]), imgui.ImVec2(tw, th))
            else:
                imgui.text_disabled("..." if name not in thumbs else "(no picture)")
            imgui.table_next_column()
            clicked, _ = imgui.selectable(
                f"{name}##row", name == sel, imgui.SelectableFlags_.allow_double_click, imgui.ImVec2(0, 0)
            )
            if clicked:
                scratch.robot_selected = sel = name
                if imgui.is_mouse_double_clicked(0):
                    out.append(A.LoadPreset(f"example-robot-data:{name}"))
            imgui.text_disabled(f"{title} ({kind})")
            imgui.table_next_column()
            imgui.text(dof)
            imgui.table_next_column()
            imgui.text(licence(name)[0])
            imgui.table_next_column()
            if imgui.small_button(f"Open##{name}"):
                out.append(A.LoadPreset(f"example-robot-data:{name}"))
            a, b = imgui.get_item_rect_min(), imgui.get_item_rect_max()
            scratch.robot_hit_boxes[name] = (a.x, a.y, b.x, b.y)
        imgui.end_table()
    if sel:
        spdx, text = licence(sel)
        ees = info[sel][1] if sel in info else "..."
        imgui.text(f"{sel}: end effectors {ees or '(none)'}")
        imgui.text(f"Licence: {spdx}")
        imgui.begin_child("licence", imgui.ImVec2(0.0, 0.0), imgui.ChildFlags_.borders)
        imgui.text_wrapped(text)
        imgui.end_child()
    else:
        imgui.text_disabled("Select a robot to see its end effectors and licence.")
    imgui.end()
    if out:  # a robot is being opened: the window gets out of its way
        scratch.show_robots = False
    return out
