"""ikplay's viewer: the interactive playground on top of :mod:`ikcore`, in folders by role.

Each folder imports only itself and the folders above it in this list (``tests/test_layering.py``
checks every import, late ones included, and that no modules import each other round a circle)::

    app/cli/        every ikplay subcommand                        may import everything below
    app/playground.py  the app: wires features, view and UI into the frame loop
    app/ui/         ImGui panels: read the state, return actions
    app/hosts/      where frames run: a glfw window or headless EGL
    app/loop/       one frame: events -> actions -> update -> draw; sessions, figures, clips
    app/view/       the state -> the 3D view's draw list (robot, overlays, framing, thumbnails)
    app/render/     OpenGL: draws a draw list; knows nothing of the state
    app/features/   what the playground can do, as functions of the state
    app/base/       plain data used everywhere: state, camera, actions, events, palette, words,
                    the solve wiring over ikcore
    app/testing/    golden images and the pytest plugin              imports nothing of app/

:mod:`ikcore` never imports ``app`` (``tests/test_boundaries.py``); no module uses another's
private names (``tests/test_layering.py``).

Module sizes: every module is under 600 lines. The largest read best whole, each one
concept: ``features/lesson_format.py`` (572, the lesson file format and its validation),
``render/scene.py`` (571, the GL renderer of a draw list),
``loop/frame_runner.py`` (563, one frame), ``features/timeline.py`` (554, one trajectory: build,
play, record, draw), ``base/actions.py`` (541, the table of actions), ``playground.py`` (541, the
wiring) and ``loop/session.py`` (540, the session format, reader and recorder). The draw list
itself (plain data, what ``render/`` draws) is ``render/draw_list.py``.
"""
