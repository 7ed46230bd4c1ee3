#version 330 core
// Anti-aliased minor/major grid lines that fade with distance from the view centre and where
// the lines get denser than a few pixels.

uniform float u_spacing;    // metres between minor lines; major lines every 10
uniform vec3 u_fade_center;
uniform float u_fade_radius;
uniform vec4 u_minor_color;
uniform vec4 u_major_color;

in vec2 v_plane;
in vec3 v_world;
out vec4 f_color;

float grid_line(vec2 coord, float width_px) {
    vec2 fw = max(fwidth(coord), vec2(1e-6));
    vec2 g = abs(fract(coord - 0.5) - 0.5) / fw;
    float line = 1.0 - clamp(min(g.x, g.y) - 0.5 * width_px + 0.5, 0.0, 1.0);
    // fade out when lines are closer than ~4 px (moire)
    float density = max(fw.x, fw.y);
    return line * (1.0 - smoothstep(0.12, 0.3, density));
}

void main() {
    float minor = grid_line(v_plane / u_spacing, 1.0);
    float major = grid_line(v_plane / (u_spacing * 10.0), 1.5);
    float fade = 1.0 - smoothstep(0.35 * u_fade_radius, u_fade_radius, distance(v_world, u_fade_center));
    vec4 c = major > 0.0 ? mix(u_minor_color * minor, u_major_color, major) : u_minor_color * minor;
    float a = max(u_minor_color.a * minor, u_major_color.a * major) * fade;
    if (a <= 0.002) discard;
    f_color = vec4(c.rgb, a);
}
