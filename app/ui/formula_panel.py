"""The formula panel: the lecture's formulas with today's numbers (View › Formulas).

Shows :func:`app.features.formulas.shown_formulas` — the lesson step's formulas, or the model's usual ones
— each as its title, the static formula (the lecture's symbols) and the live form with the
current numbers, a matrix as a small table. It is drawn *after* the frame's update step, so the
numbers are those of the pose this frame shows (a drag never shows last frame's θ). Text uses
the UI font with the maths fonts merged in (:func:`app.loop.frame_runner.maths_font`), at the UI scale,
so presentation mode (P) draws it at its large size.
"""

from __future__ import annotations

from imgui_bundle import imgui

from app.base import actions as A
from app.base.palette import palette_for
from app.base.state import AppState
from app.features import formulas as F
from app.features.formulas.context import Formula, Matrix
from app.ui.scale import px

PANEL_W = 440.0
"""the panel's width at UI scale 1 (at most 42 % of the 3D view's width)."""


def formula_panel_rect(
    view_rect: tuple[int, int, int, int] | None, frame_w: float, frame_h: float, ui_scale: float = 1.0
) -> tuple[float, float, float, float]:
    """(x, y, w, h) in pixels: where the formula panel may be, at most — the 3D view's left part,
    ``min(PANEL_W·scale, 42 % of the view)`` wide, as high as the view less margins (the panel
    auto-sizes its height to its formulas, never beyond). For the camera framing, which should
    keep the figure out of it (the free part of the view is right of ``x + w``)."""
    x0, y0, vw, vh = view_rect or (0, 0, int(frame_w), int(frame_h))
    m = 8.0 * ui_scale
    w = min(PANEL_W * ui_scale, 0.42 * vw)
    return (x0 + m, y0 + m, w, max(vh - 2 * m, 80.0 * ui_scale))


def formula_panel(
    state: AppState, view_rect: tuple[int, int, int, int] | None, frame_w: float, frame_h: float
) -> tuple[list[A.Action], list[Formula]]:
    """Draw the panel at the 3D view's top-left corner (the lecture arm reaches to the right);
    returns (actions, the formulas shown).

    The only action is closing it (``Toggle("show_formulas")``).
    """
    out: list[A.Action] = []
    if not state.ui.show_formulas:
        return out, []
    shown = F.formulas(F.shown_formulas(state), state)
    x, y, w, h = formula_panel_rect(view_rect, frame_w, frame_h, px(1.0))
    imgui.set_next_window_pos(imgui.ImVec2(x, y), imgui.Cond_.always)
    imgui.set_next_window_size_constraints(imgui.ImVec2(w, 0), imgui.ImVec2(w, h))
    imgui.set_next_window_bg_alpha(0.8)
    flags = (
        imgui.WindowFlags_.no_move
        | imgui.WindowFlags_.always_auto_resize
        | imgui.WindowFlags_.no_collapse
        | imgui.WindowFlags_.no_saved_settings
        | imgui.WindowFlags_.no_focus_on_appearing
    )
    visible, still_open = imgui.begin("Formulas", True, flags)
    if visible:
        accent = palette_for(state.ui.present).target_selected
        for k, f in enumerate(shown):
            if k:
                imgui.separator()
            imgui.push_text_wrap_pos(0.0)
            imgui.text_colored(imgui.ImVec4(*accent[:3], 1.0), f.title)
            for line in f.static:
                imgui.text(line)
            imgui.pop_text_wrap_pos()
            if f.applies:
                imgui.indent(px(10))
                for j, line in enumerate(f.live):
                    if isinstance(line, Matrix):
                        _matrix(line, f"{f.id}{j}")
                    else:
                        imgui.push_text_wrap_pos(0.0)
                        imgui.text(line)
                        imgui.pop_text_wrap_pos()
                imgui.unindent(px(10))
            if f.note:
                imgui.push_text_wrap_pos(0.0)
                imgui.text_disabled(f.note)
                imgui.pop_text_wrap_pos()
    imgui.end()
    if still_open is False:
        out.append(A.Toggle("show_formulas"))
    return out, shown


def _matrix(m: Matrix, key: str) -> None:
    """A matrix as a table: its name, then one column per matrix column (headed by its label);
    as many columns as fit the panel's width, then "… k more columns"."""
    cols = len(m.cells[0]) if m.cells else 0
    if not cols:
        return
    style = imgui.get_style()
    pad = 2 * style.cell_padding.x
    widest = max(imgui.calc_text_size(c).x for row in m.cells for c in row)
    widest = max(widest, *(imgui.calc_text_size(c).x for c in m.col_labels)) if m.col_labels else widest
    room = imgui.get_content_region_avail().x - imgui.calc_text_size(m.name).x - pad
    fit = max(1, min(cols, int(room // (widest + pad))))
    flags = imgui.TableFlags_.sizing_fixed_fit | imgui.TableFlags_.borders_outer_v
    if not imgui.begin_table(f"##m{key}", fit + 1, flags):
        return
    if m.col_labels:
        imgui.table_next_row()
        imgui.table_next_column()
        for lab in m.col_labels[:fit]:
            imgui.table_next_column()
            imgui.text_disabled(lab)
    for i, row in enumerate(m.cells):
        imgui.table_next_row()
        imgui.table_next_column()
        imgui.text(m.name if i == 0 else "")
        for cell in row[:fit]:
            imgui.table_next_column()
            imgui.text(cell)
    imgui.end_table()
    more = m.more_columns + cols - fit
    if more:
        imgui.text_disabled(f"… {more} more column{'s' if more > 1 else ''}")
