#version 330 core
// Translucent triangles (e.g. reachable workspace), per-vertex sRGB colour + alpha.
uniform mat4 u_view_proj;
in vec3 in_pos;
in vec4 in_color;
out vec4 v_color;

void main() {
    v_color = in_color;
    gl_Position = u_view_proj * vec4(in_pos, 1.0);
}
