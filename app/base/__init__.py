"""Plain data used everywhere, and the one bridge to the solvers.

* :mod:`~app.base.state` — :class:`~app.base.state.AppState`, the playground's whole state
  (plain data; changed only by the update step, :mod:`app.loop.update`).
* :mod:`~app.base.actions` — what the user asked for, as frozen dataclasses.
* :mod:`~app.base.events` — input events (keys, mouse, resize), host-independent.
* :mod:`~app.base.camera` — the orbit camera (plain data and its maths) and the named views.
* :mod:`~app.base.palette`, :mod:`~app.base.words` — colours, the lecture's words for things.
* :mod:`~app.base.model_scale` — one characteristic length per model, for glyph sizes.
* :mod:`~app.base.solving` — state -> ikcore problem, a solve, a stepped solve, the race, all
  kept on the state.

May import: :mod:`ikcore`, numpy, and nothing else of ``app`` (no GL, no ImGui).
"""
