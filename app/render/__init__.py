"""moderngl rendering: the 3D view's draw list (:mod:`~app.render.draw_list`, plain data, no GL),
the instanced scene renderer (:mod:`~app.render.scene`), the ImGui renderer, the anti-aliased
scene target, shader loading, GPU buffers and meshes.

It draws what it is given (a :class:`~app.render.draw_list.SceneDrawList`, a camera) and knows nothing
of the playground's state. May import: :mod:`app.base` (camera, palette) and nothing else of
``app`` — never the frame loop, the hosts or the commands (the demo scene and the frame-time
benchmark that run it are :mod:`app.cli.demo` and :mod:`app.cli.bench_render`).
"""
