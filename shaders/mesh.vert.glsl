#version 330 core
// Instanced capsules, spheres and cylinders (one unit mesh per kind, same instance layout).
// A unit-mesh vertex is `base + radius * R * offset` where base = mix(p0, p1, end) and R maps
// +z onto the instance axis p1 - p0. Capsule: cylinder + hemispheres; sphere: p0 == p1.

uniform mat4 u_view;
uniform mat4 u_proj;

in vec3 in_offset;   // unit-radius offset in the local frame (z along the axis)
in vec3 in_normal;   // local normal
in float in_end;     // 0 -> attached to p0, 1 -> attached to p1

in vec3 i_p0;        // world metres
in vec3 i_p1;
in float i_radius;   // metres
in vec4 i_color;     // sRGB + alpha

out vec3 v_world;
out vec3 v_normal;
out vec4 v_color;

void main() {
    vec3 axis = i_p1 - i_p0;
    float len = length(axis);
    vec3 z = len > 1e-9 ? axis / len : vec3(0.0, 0.0, 1.0);
    vec3 helper = abs(z.z) < 0.9 ? vec3(0.0, 0.0, 1.0) : vec3(1.0, 0.0, 0.0);
    vec3 x = normalize(cross(helper, z));
    vec3 y = cross(z, x);
    mat3 R = mat3(x, y, z);
    vec3 world = mix(i_p0, i_p1, in_end) + i_radius * (R * in_offset);
    v_world = world;
    v_normal = R * in_normal;
    v_color = i_color;
    gl_Position = u_proj * u_view * vec4(world, 1.0);
}
