#version 330 core
// Screen-space wide lines: each segment instance is expanded into a quad `width` pixels wide
// plus an anti-aliasing fringe. Plain lines get square caps of half the width; grid segments
// (u_grid = 1) join end to end without caps and use a thinner fringe. i_alpha scales the
// alpha at p0 / p1 (the CPU computes the grid fade there).

uniform mat4 u_view_proj;
uniform vec2 u_viewport;      // framebuffer size, pixels
uniform float u_depth_bias;   // clip-space z offset (times w) towards the eye
uniform float u_grid;

in vec2 in_corner;            // x: 0 -> p0, 1 -> p1; y: -1 / +1 side

in vec3 i_p0;
in vec3 i_p1;
in vec4 i_color;
in float i_width;             // pixels
in vec2 i_alpha;              // alpha multiplier at p0, p1

out vec4 v_color;
out float v_dist;             // signed distance from the centre line, pixels
out float v_half_width;

void main() {
    vec4 c0 = u_view_proj * vec4(i_p0, 1.0);
    vec4 c1 = u_view_proj * vec4(i_p1, 1.0);
    const float EPS = 1e-5;
    // clip the segment to w > EPS so both ends have a valid perspective divide
    if (c0.w < EPS && c1.w < EPS) {
        gl_Position = vec4(2.0, 2.0, 2.0, 1.0);
        v_color = vec4(0.0);
        v_dist = 0.0;
        v_half_width = 0.0;
        return;
    }
    if (c0.w < EPS) c0 = mix(c0, c1, (EPS - c0.w) / (c1.w - c0.w));
    if (c1.w < EPS) c1 = mix(c1, c0, (EPS - c1.w) / (c0.w - c1.w));
    vec2 s0 = c0.xy / c0.w * 0.5 * u_viewport;
    vec2 s1 = c1.xy / c1.w * 0.5 * u_viewport;
    vec2 d = s1 - s0;
    float l = length(d);
    vec2 dir = l > 1e-6 ? d / l : vec2(1.0, 0.0);
    vec2 nrm = vec2(-dir.y, dir.x);
    float hw = 0.5 * max(i_width, 1.0);
    float ext = hw + (u_grid > 0.5 ? 0.5 : 1.0);
    bool first = in_corner.x < 0.5;
    vec4 c = first ? c0 : c1;
    float cap = u_grid > 0.5 ? 0.0 : hw;
    vec2 off = nrm * in_corner.y * ext + dir * (first ? -cap : cap);
    gl_Position = c + vec4(off * 2.0 / u_viewport * c.w, -u_depth_bias * c.w, 0.0);
    v_color = vec4(i_color.rgb, i_color.a * (first ? i_alpha.x : i_alpha.y));
    v_dist = in_corner.y * ext;
    v_half_width = hw;
}
