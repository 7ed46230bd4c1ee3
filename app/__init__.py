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

:mod:`ikcore` never imports ``app`` (``tests/test_boundaries.py``).
"""
