"""moderngl rendering: shader loading, the instanced 3D scene renderer and its draw list, the
ImGui renderer, the anti-aliased scene target.

It draws what it is given (a :class:`~app.render.scene.SceneDrawList`, a camera) and knows nothing
of the playground's state. May import: :mod:`app.base` (camera, palette) and nothing else of
``app`` — never the frame loop, the hosts or the commands (the demo scene and the frame-time
benchmark that run it are :mod:`app.cli.demo` and :mod:`app.cli.bench_render`).
"""
