#version 330 core
// Soft Lambert (wrapped) key light + hemisphere ambient + a little Blinn-Phong specular and rim.
// Colours are sRGB; lighting happens in (gamma 2 approximated) linear space, which keeps the
// shader cheap on software rasterisers (one pow per fragment).

uniform vec3 u_light_dir;   // unit, world, pointing towards the light
uniform vec3 u_eye;         // world eye position (perspective)
uniform vec3 u_view_dir;    // unit forward vector (used when u_ortho > 0.5)
uniform float u_ortho;

in vec3 v_world;
in vec3 v_normal;
in vec4 v_color;

out vec4 f_color;

const vec3 SKY = vec3(0.95, 0.97, 1.0);
const vec3 GROUND = vec3(0.32, 0.30, 0.28);

void main() {
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    vec3 v = u_ortho > 0.5 ? -u_view_dir : normalize(u_eye - v_world);
    vec3 base = v_color.rgb * v_color.rgb;
    float ndl = dot(n, u_light_dir);
    float diffuse = max((ndl + 0.35) / 1.35, 0.0);
    vec3 hemi = mix(GROUND, SKY, 0.5 + 0.5 * n.z);
    vec3 h = normalize(u_light_dir + v);
    float spec = pow(max(dot(n, h), 0.0), 40.0) * 0.22 * step(0.0, ndl);
    float f = 1.0 - max(dot(n, v), 0.0);
    float rim = f * f * f * 0.10;
    vec3 col = base * (0.38 * hemi + 0.78 * diffuse) + vec3(spec) + rim * hemi;
    f_color = vec4(sqrt(max(col, vec3(0.0))), v_color.a);
}
