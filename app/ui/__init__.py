"""The ImGui panels. Each is a function ``(state, ...) -> list[Action]``: it reads the state and
returns what the user asked for; the update step applies it.

* :mod:`~app.ui.menus` — the menu bar, the File popups, the error popup.
* :mod:`~app.ui.model_panel`, :mod:`~app.ui.solver_panel` — the docked side panels.
* :mod:`~app.ui.bars` — presentation mode's toolbar, the status bar, the help overlay.
* :mod:`~app.ui.analysis_panel` (with :mod:`~app.ui.analysis_lecture`), :mod:`~app.ui.formula_panel`,
  :mod:`~app.ui.timeline_panel`, :mod:`~app.ui.lesson_panel`, :mod:`~app.ui.gallery`,
  :mod:`~app.ui.user_solver`, :mod:`~app.ui.gizmo` — the other windows.
* :mod:`~app.ui.common` — what the panels share; :mod:`~app.ui.scale` — the UI scale.

May import: :mod:`app.loop` (the shortcut table, export sizes), :mod:`app.view`,
:mod:`app.features`, :mod:`app.base`; not the hosts, the playground or the commands.
"""
