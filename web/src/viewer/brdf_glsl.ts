// GLSL ES 3.0 mirror of common/brdf/brdf.cc (and of brdf.ts): the same functions, the same
// clamps, the same rejection of grazing configurations. Needs the defines NUM_BASES, NUM_BINS,
// FRESNEL_SCHLICK (0/1) and SHADOWING_VCAVITY (0/1), and the uniforms declared here.

export const kBrdfGlsl = /* glsl */ `
// T_b(theta_h_k): texel (k, b) of an N x B RGBA float texture, read unfiltered.
uniform sampler2D uTable;
uniform vec3 uDiffuse[NUM_BASES];  // rho_d per basis, linear RGB
uniform float uThetaMax;           // radians
uniform float uF0;                 // Schlick normal-incidence reflectance

const float kPi = 3.14159265358979;

struct Angles {
  float cosI;    // n . i
  float cosO;    // n . o
  float cosH;    // n . h
  float cosD;    // i . h
  float thetaH;  // radians
};

// False when i or o is below the surface or within 1e-4 of grazing (brdf.cc MakeBrdfAngles).
bool makeAngles(vec3 n, vec3 toLight, vec3 toViewer, out Angles a) {
  a.cosI = dot(n, toLight);
  a.cosO = dot(n, toViewer);
  if (a.cosI <= 1e-4 || a.cosO <= 1e-4) return false;
  vec3 s = toLight + toViewer;
  float len = length(s);
  if (len < 1e-12) return false;
  vec3 h = s / len;
  a.cosH = clamp(dot(n, h), -1.0, 1.0);
  a.cosD = clamp(dot(toLight, h), 0.0, 1.0);
  // atan of |n x h| over n.h rather than acos(n.h): float acos loses theta_h near the peak,
  // where the sqrt bin mapping is densest.
  a.thetaH = atan(length(cross(n, h)), dot(n, h));
  return true;
}

// T_b(theta_h), linear between bins in k = (N-1) sqrt(theta_h / theta_max); 0 beyond theta_max.
vec3 lookupSpecular(int b, float thetaH) {
  if (thetaH > uThetaMax) return vec3(0.0);
  float x = float(NUM_BINS - 1) * sqrt(max(0.0, thetaH) / uThetaMax);
  int k = min(int(x), NUM_BINS - 2);
  float t = clamp(x - float(k), 0.0, 1.0);
  vec3 t0 = texelFetch(uTable, ivec2(k, b), 0).rgb;
  vec3 t1 = texelFetch(uTable, ivec2(k + 1, b), 0).rgb;
  return (1.0 - t) * t0 + t * t1;
}

// Cook-Torrance V-cavity shadowing-masking.
float shadowingG(Angles a) {
#if SHADOWING_VCAVITY
  if (a.cosD <= 0.0) return 0.0;
  float g = 2.0 * a.cosH / a.cosD;
  return clamp(min(g * a.cosO, g * a.cosI), 0.0, 1.0);
#else
  return 1.0;
#endif
}

// F(theta_d) / F(0).
float fresnelRatio(float cosD) {
#if FRESNEL_SCHLICK
  float m = 1.0 - clamp(cosD, 0.0, 1.0);
  float m5 = m * m * m * m * m;
  return (uF0 + (1.0 - uF0) * m5) / uF0;
#else
  return 1.0;
#endif
}

// sum_b w_b f_b(i, o), split into the diffuse and the specular parts (1/sr).
void evalMixture(Angles a, float w[NUM_BASES], out vec3 fd, out vec3 fs) {
  fd = vec3(0.0);
  fs = vec3(0.0);
  float scale = shadowingG(a) * fresnelRatio(a.cosD) / (4.0 * a.cosI * a.cosO);
  for (int b = 0; b < NUM_BASES; ++b) {
    if (w[b] <= 0.0) continue;
    fd += w[b] * uDiffuse[b] / kPi;
    fs += w[b] * lookupSpecular(b, a.thetaH) * scale;
  }
}
`;
