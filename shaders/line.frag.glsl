#version 330 core
in vec4 v_color;
in float v_dist;
in float v_half_width;
out vec4 f_color;

void main() {
    float coverage = clamp(v_half_width + 0.5 - abs(v_dist), 0.0, 1.0);
    if (coverage <= 0.0) discard;
    f_color = vec4(v_color.rgb, v_color.a * coverage);
}
