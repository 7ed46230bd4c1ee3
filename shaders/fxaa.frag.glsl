#version 330 core
// FXAA (the classic compact variant of Lottes' algorithm): blur along the local edge direction
// estimated from the luma of the four diagonal neighbours.
uniform sampler2D u_texture;
uniform vec2 u_inv_size;    // 1 / framebuffer size
in vec2 v_uv;
out vec4 f_color;

const float REDUCE_MIN = 1.0 / 128.0;
const float REDUCE_MUL = 1.0 / 8.0;
const float SPAN_MAX = 8.0;
const vec3 LUMA = vec3(0.299, 0.587, 0.114);

void main() {
    vec3 nw = texture(u_texture, v_uv + vec2(-1.0, -1.0) * u_inv_size).rgb;
    vec3 ne = texture(u_texture, v_uv + vec2(1.0, -1.0) * u_inv_size).rgb;
    vec3 sw = texture(u_texture, v_uv + vec2(-1.0, 1.0) * u_inv_size).rgb;
    vec3 se = texture(u_texture, v_uv + vec2(1.0, 1.0) * u_inv_size).rgb;
    vec3 m = texture(u_texture, v_uv).rgb;
    float lnw = dot(nw, LUMA), lne = dot(ne, LUMA), lsw = dot(sw, LUMA), lse = dot(se, LUMA);
    float lm = dot(m, LUMA);
    float lmin = min(lm, min(min(lnw, lne), min(lsw, lse)));
    float lmax = max(lm, max(max(lnw, lne), max(lsw, lse)));
    vec2 dir = vec2(-((lnw + lne) - (lsw + lse)), (lnw + lsw) - (lne + lse));
    float reduce = max((lnw + lne + lsw + lse) * 0.25 * REDUCE_MUL, REDUCE_MIN);
    float rcp_min = 1.0 / (min(abs(dir.x), abs(dir.y)) + reduce);
    dir = clamp(dir * rcp_min, vec2(-SPAN_MAX), vec2(SPAN_MAX)) * u_inv_size;
    vec3 a = 0.5 * (texture(u_texture, v_uv + dir * (1.0 / 3.0 - 0.5)).rgb
                    + texture(u_texture, v_uv + dir * (2.0 / 3.0 - 0.5)).rgb);
    vec3 b = a * 0.5 + 0.25 * (texture(u_texture, v_uv - dir * 0.5).rgb
                               + texture(u_texture, v_uv + dir * 0.5).rgb);
    float lb = dot(b, LUMA);
    f_color = vec4((lb < lmin || lb > lmax) ? a : b, 1.0);
}
