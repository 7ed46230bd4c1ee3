"""The ImGui panels. Each is a function ``(state, ...) -> list[Action]``: it reads the state and
returns what the user asked for; the update step applies it. :mod:`~app.ui.common` holds what the
panels share, :mod:`~app.ui.scale` the UI scale.

May import: :mod:`app.loop` (the shortcut table, export sizes), :mod:`app.view`,
:mod:`app.features`, :mod:`app.base`; not the hosts, the playground or the commands.
"""
