"""moderngl rendering: shader loading, the instanced 3D scene renderer, the ImGui renderer,
the anti-aliased scene target, a demo scene and a benchmark."""
