#version 330 core
// Instanced triangle meshes (a robot's URDF visuals): one vertex buffer per mesh, one instance
// per placement. Shaded by mesh.frag.glsl, the same lighting as the capsules.
// The instance gives the world transform as three rows of a 3x4 matrix (it may scale and mirror)
// and the normal matrix (inverse transpose of its 3x3 part) as three rows.

uniform mat4 u_view;
uniform mat4 u_proj;

in vec3 in_pos;      // mesh frame, metres
in vec3 in_normal;   // mesh frame, unit
in vec4 in_color;    // the file's material colour (sRGB + alpha), white when it has none

in vec4 i_m0;        // world transform rows
in vec4 i_m1;
in vec4 i_m2;
in vec3 i_n0;        // normal matrix rows
in vec3 i_n1;
in vec3 i_n2;
in vec4 i_color;     // sRGB + alpha: multiplies the vertex colour (a tint, or the link colour)
in float i_vcol;     // 1 = use the vertex colours, 0 = i_color alone

out vec3 v_world;
out vec3 v_normal;
out vec4 v_color;

void main() {
    vec4 p = vec4(in_pos, 1.0);
    vec3 world = vec3(dot(i_m0, p), dot(i_m1, p), dot(i_m2, p));
    v_world = world;
    v_normal = vec3(dot(i_n0, in_normal), dot(i_n1, in_normal), dot(i_n2, in_normal));
    v_color = vec4(mix(vec3(1.0), in_color.rgb, i_vcol) * i_color.rgb, i_color.a);
    gl_Position = u_proj * u_view * vec4(world, 1.0);
}
