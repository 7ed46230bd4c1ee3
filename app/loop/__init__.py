"""One frame of the playground, and what records or re-draws frames.

* :mod:`~app.loop.frame_runner` — :class:`~app.loop.frame_runner.FrameRunner`: a frame's events,
  the app's ``build`` callback, the 3D scene and the UI drawn (every host runs the same frames).
* :mod:`~app.loop.input` — events -> actions for the 3D view (drag, orbit, pick; key shortcuts).
* :mod:`~app.loop.update` — the one update step: actions -> the state (calls the features).
* :mod:`~app.loop.session` — recorded sessions (the events per frame) and the recorder.
* :mod:`~app.loop.export`, :mod:`~app.loop.clip`, :mod:`~app.loop.gif` — File › Export figure /
  clip: more frames of the running app drawn offscreen, saved as PNG or GIF.

May import: :mod:`app.view`, :mod:`app.render`, :mod:`app.features`, :mod:`app.base`; not the
hosts, the UI panels, the playground or the commands.
"""
