#version 330 core
// A square patch of a plane through `u_center` spanned by u_axis_u / u_axis_v.

uniform mat4 u_view_proj;
uniform vec3 u_center;
uniform vec3 u_axis_u;
uniform vec3 u_axis_v;
uniform float u_extent;     // half side, metres

in vec2 in_pos;             // [-1, 1]^2

out vec2 v_plane;           // plane coordinates, metres
out vec3 v_world;

void main() {
    vec3 world = u_center + (u_axis_u * in_pos.x + u_axis_v * in_pos.y) * u_extent;
    v_plane = vec2(dot(world, u_axis_u), dot(world, u_axis_v));
    v_world = world;
    gl_Position = u_view_proj * vec4(world, 1.0);
}
