#version 330 core
// Dear ImGui's untextured triangles (every vertex at the font atlas's white pixel, whose texel
// is exactly 1): the colour alone, no texture fetch (app/render/imgui_renderer.py).
uniform mat4 u_proj;
in vec2 in_pos;
in vec4 in_color;
out vec4 v_color;

void main() {
    v_color = in_color;
    gl_Position = u_proj * vec4(in_pos, 0.0, 1.0);
}
