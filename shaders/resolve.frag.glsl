#version 330 core
// MSAA resolve inside a scissor rectangle around the meshes: colour = mean of the samples,
// depth = sample 0 (so later single-sample passes are occluded by the meshes).
uniform sampler2DMS u_texture;
uniform sampler2DMS u_depth;
uniform int u_samples;
out vec4 f_color;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 c = vec4(0.0);
    for (int i = 0; i < u_samples; ++i) c += texelFetch(u_texture, p, i);
    f_color = c / float(u_samples);
    gl_FragDepth = texelFetch(u_depth, p, 0).r;
}
