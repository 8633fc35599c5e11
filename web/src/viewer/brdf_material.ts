// The native model's material as a three.js ShaderMaterial (GLSL ES 3.0): per fragment the
// interpolated shading normal and basis weights, the mixture BRDF of brdf_glsl.ts, and either
// a point light (radiance = f kappa falloff (n.i) / r^2, shadowed) or an environment
// (environments.ts). Output is display-referred: exposure, clip, then the sRGB curve.

import * as THREE from 'three';
import { lookupSpecular } from './brdf';
import { kBrdfGlsl } from './brdf_glsl';
import { environmentDefines, environmentUniforms, kEnvironmentGlsl, updateDefines } from './environment_glsl';
import type { Environment } from './environments';
import type { Materials } from './native_model';
import { kShadowGlsl } from './shadow';

// Lobe samples per fragment for the environment's specular part: kEnvU strata in
// u = sqrt(theta_h / theta_max) (the table's own spacing, dense near the peak) times kEnvPhi in
// azimuth, rotated per pixel.
export const kEnvU = 8;
export const kEnvPhi = 6;

export type ViewName = 'full' | 'albedo' | 'normals' | 'specular' | 'weights' | `basis${number}`;
export const kViewNames = ['full', 'albedo', 'normals', 'specular', 'weights'] as const;

// Colours of the bases in the weights view (sRGB).
const kPalette = [
  [0.9, 0.3, 0.25], [0.25, 0.6, 0.95], [0.35, 0.8, 0.35], [0.95, 0.8, 0.2],
  [0.7, 0.4, 0.9], [0.2, 0.85, 0.85], [0.95, 0.55, 0.2], [0.85, 0.85, 0.85],
];

export const kSrgbGlsl = /* glsl */ `
vec3 srgbEncode(vec3 c) {
  c = clamp(c, 0.0, 1.0);
  return mix(12.92 * c, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}
`;

const kVertexShader = /* glsl */ `
in vec4 weights0;
#if NUM_BASES > 4
in vec4 weights1;
#endif
out vec3 vPosW;
out vec3 vNormalW;
out vec4 vW0;
out vec4 vW1;
void main() {
  vec4 pw = modelMatrix * vec4(position, 1.0);
  vPosW = pw.xyz;
  vNormalW = mat3(modelMatrix) * normal;  // rotation and translation only
  vW0 = weights0;
#if NUM_BASES > 4
  vW1 = weights1;
#else
  vW1 = vec4(0.0);
#endif
  gl_Position = projectionMatrix * viewMatrix * pw;
}
`;

// VIEW (0 full, 1 albedo, 2 normals, 3 specular, 4 weights) and LIGHT_ENV (0 point light, 1
// environment) are defines, not uniforms: each combination compiles to a program holding only
// its own code, which matters on software rasterisers (SwiftShader pays for untaken branches).
const kFragmentMain = /* glsl */ `
layout(location = 0) out highp vec4 fragColor;
in vec3 vPosW;
in vec3 vNormalW;
in vec4 vW0;
in vec4 vW1;
uniform int uBasis;       // >= 0: that basis alone (one-hot weights)
uniform vec3 uLightPos;   // world
uniform vec3 uLightIntensity;  // kappa, linear RGB (radiant intensity)
uniform vec3 uLightAxis;  // beam axis for the falloff, world
uniform float uFalloffExp;
uniform vec4 uEnvLobe[ENV_U];  // cos theta_j, sin theta_j, theta_j, unused
uniform vec3 uEnvT[NUM_BASES * ENV_U];  // lobe mass of basis b in stratum j, per azimuth
uniform vec3 uSunIrradiance;
uniform float uExposure;  // linear factor, 2^EV
uniform vec3 uPalette[8];

void loadWeights(out float w[NUM_BASES]) {
  for (int b = 0; b < NUM_BASES; ++b) {
    w[b] = uBasis >= 0 ? (b == uBasis ? 1.0 : 0.0) : (b < 4 ? vW0[b] : vW1[b - 4]);
  }
}

// Adds the radiance of a light from direction i with irradiance E (at normal incidence).
void shadeLight(vec3 n, vec3 gn, vec3 o, vec3 i, vec3 E, float w[NUM_BASES], inout vec3 ld, inout vec3 ls) {
  if (dot(gn, i) <= 0.0) return;  // no light through the back of the geometric surface
  Angles a;
  if (!makeAngles(n, i, o, a)) return;
  vec3 fd, fs;
  evalMixture(a, w, fd, fs);
  ld += fd * E * a.cosI;
  ls += fs * E * a.cosI;
}

#if LIGHT_ENV
// Duff et al. 2017 orthonormal basis around n.
void makeFrame(vec3 n, out vec3 t, out vec3 b) {
  float s = n.z >= 0.0 ? 1.0 : -1.0;
  float a = -1.0 / (s + n.z);
  float c = n.x * n.y * a;
  t = vec3(1.0 + s * n.x * n.x * a, s * c, -s * n.x);
  b = vec3(c, s + n.y * n.y * a, -n.y);
}

// Interleaved gradient noise in [0, 1): per-pixel rotation of the azimuth strata.
float pixelNoise(vec2 p) {
  return fract(52.9829189 * fract(dot(p, vec2(0.06711056, 0.00583715))));
}

// n, gn, o in the environment frame.
void shadeEnvironment(vec3 n, vec3 gn, vec3 o, float w[NUM_BASES], inout vec3 ld, inout vec3 ls) {
  float cosO = dot(n, o);
  if (cosO <= 1e-4) return;
  vec3 rho = vec3(0.0);
  for (int b = 0; b < NUM_BASES; ++b) if (w[b] > 0.0) rho += w[b] * uDiffuse[b];
  ld += rho / kPi * envIrradiance(n);
  // Specular: f_s (n.i) / pdf(i) with h drawn at theta_j and i = reflect(-o, h).
  vec3 t, bt;
  makeFrame(n, t, bt);
  // The azimuths' unit vectors, once per fragment (trigonometry is dear on software GL).
  vec3 azimuth[ENV_PHI];
  float phi0 = 6.28318530718 * pixelNoise(gl_FragCoord.xy) / float(ENV_PHI);
  for (int k = 0; k < ENV_PHI; ++k) {
    float phi = phi0 + 6.28318530718 * float(k) / float(ENV_PHI);
    azimuth[k] = cos(phi) * t + sin(phi) * bt;
  }
  for (int j = 0; j < ENV_U; ++j) {
    vec3 tmix = vec3(0.0);
    for (int b = 0; b < NUM_BASES; ++b) if (w[b] > 0.0) tmix += w[b] * uEnvT[b * ENV_U + j];
    if (tmix == vec3(0.0)) continue;
    vec4 lobe = uEnvLobe[j];
    for (int k = 0; k < ENV_PHI; ++k) {
      vec3 h = azimuth[k] * lobe.y + n * lobe.x;
      float oh = dot(o, h);
      if (oh <= 0.0) continue;
      vec3 i = 2.0 * oh * h - o;
      float cosI = dot(n, i);
      if (cosI <= 1e-4 || dot(gn, i) <= 0.0) continue;
      Angles a = Angles(cosI, cosO, lobe.x, clamp(oh, 0.0, 1.0), lobe.z);
      ls += tmix * (shadowingG(a) * fresnelRatio(a.cosD) * oh / cosO) * envSmooth(i);
    }
  }
  if (uSunIrradiance != vec3(0.0)) shadeLight(n, gn, o, uSunDirEnv, uSunIrradiance, w, ld, ls);
}
#endif

void main() {
  vec3 n = normalize(vNormalW);
  float w[NUM_BASES];
  loadWeights(w);
#if VIEW == 1
  vec3 rho = vec3(0.0);
  for (int b = 0; b < NUM_BASES; ++b) rho += w[b] * uDiffuse[b];
  fragColor = vec4(srgbEncode(rho), 1.0);
#elif VIEW == 2
  fragColor = vec4(n * 0.5 + 0.5, 1.0);
#elif VIEW == 4
  vec3 c = vec3(0.0);
  for (int b = 0; b < NUM_BASES; ++b) c += w[b] * uPalette[b];
  fragColor = vec4(c, 1.0);
#else
  vec3 o = normalize(cameraPosition - vPosW);
  vec3 gn = normalize(cross(dFdx(vPosW), dFdy(vPosW)));
  if (dot(gn, o) < 0.0) gn = -gn;
  vec3 ld = vec3(0.0), ls = vec3(0.0);
#if LIGHT_ENV
  shadeEnvironment(uEnvFromWorld * n, uEnvFromWorld * gn, uEnvFromWorld * o, w, ld, ls);
#else
  vec3 d = uLightPos - vPosW;
  float r2 = dot(d, d);
  vec3 i = d * inversesqrt(r2);
  float falloff = 1.0;
  if (uFalloffExp > 0.0) {
    float c = dot(uLightAxis, -i);
    falloff = c > 0.0 ? pow(c, uFalloffExp) : 0.0;
  }
  float vis = falloff > 0.0 ? shadowVisibility(vPosW, gn) : 0.0;
  shadeLight(n, gn, o, i, uLightIntensity * (falloff * vis / r2), w, ld, ls);
#endif
  vec3 radiance = VIEW == 3 ? ls : ld + ls;
  fragColor = vec4(srgbEncode(radiance * uExposure), 1.0);
#endif
}
`;

// (view, basis) uniforms of a view name; throws on an unknown one.
export function viewCode(view: string, numBases: number): { view: number; basis: number } {
  const m = /^basis(\d+)$/.exec(view);
  if (m) {
    const b = Number(m[1]);
    if (b >= numBases) throw new Error(`view "${view}": the model has ${numBases} bases (basis0..basis${numBases - 1})`);
    return { view: 0, basis: b };
  }
  const index = (kViewNames as readonly string[]).indexOf(view);
  if (index < 0) throw new Error(`unknown view "${view}"; one of ${kViewNames.join(', ')}, basis0..`);
  return { view: index, basis: -1 };
}

// The N x B table texture: texel (k, b) = T_b(theta_h_k).
function tableTexture(materials: Materials): THREE.DataTexture {
  const n = materials.model.numBins;
  const nb = materials.bases.length;
  const data = new Float32Array(4 * n * nb);
  materials.bases.forEach((basis, b) => {
    for (let k = 0; k < n; ++k) for (let c = 0; c < 3; ++c) data[4 * (b * n + k) + c] = basis.specular[3 * k + c];
  });
  const tex = new THREE.DataTexture(data, n, nb, THREE.RGBAFormat, THREE.FloatType);
  tex.minFilter = THREE.NearestFilter;
  tex.magFilter = THREE.NearestFilter;
  tex.generateMipmaps = false;
  tex.needsUpdate = true;
  return tex;
}

// The environment's lobe samples. Half vectors are drawn at theta_j = theta_max u_j^2 (u_j the
// midpoints of kEnvU strata of u) and kEnvPhi azimuths; a sample's weight for basis b is the
// lobe's mass over its stratum, M_bj / kEnvPhi with
//   M_bj = integral over the stratum of T_b(theta(u)) 2 pi sin(theta) (dtheta/du) du,
// the solid-angle integral of T over those half vectors (the shader applies the rest of
// f_s (n.i) / pdf: G F (o.h) / (n.o), the 4 (o.h) of the reflection's Jacobian included).
// Integrating T over the stratum, rather than taking it at theta_j, keeps the fitted tables'
// plateaus and steps from biasing the sum (a few percent with point values).
function lobeSamples(materials: Materials): { lobe: THREE.Vector4[]; table: THREE.Vector3[] } {
  const thetaMax = materials.model.thetaMaxRad;
  const kSubsteps = 64;
  const lobe: THREE.Vector4[] = [];
  for (let j = 0; j < kEnvU; ++j) {
    const theta = thetaMax * ((j + 0.5) / kEnvU) ** 2;
    lobe.push(new THREE.Vector4(Math.cos(theta), Math.sin(theta), theta, 0));
  }
  const table: THREE.Vector3[] = [];
  for (const basis of materials.bases) {
    for (let j = 0; j < kEnvU; ++j) {
      const mass = new THREE.Vector3();
      for (let q = 0; q < kSubsteps; ++q) {
        const u = (j + (q + 0.5) / kSubsteps) / kEnvU;
        const theta = thetaMax * u * u;
        const jacobian = (2 * Math.PI * Math.sin(theta) * 2 * thetaMax * u) / (kEnvU * kSubsteps);
        mass.add(new THREE.Vector3(...lookupSpecular(basis, materials.model, theta)).multiplyScalar(jacobian));
      }
      table.push(mass.divideScalar(kEnvPhi));
    }
  }
  return { lobe, table };
}

export class BrdfMaterial {
  readonly material: THREE.ShaderMaterial;
  // Shared with the background, which shows the same environment.
  readonly envUniforms: Record<string, THREE.IUniform>;
  private readonly table: THREE.DataTexture;
  private readonly numBases: number;

  constructor(materials: Materials, shadowUniforms: Record<string, THREE.IUniform>, environment: Environment) {
    const { model, bases } = materials;
    this.numBases = bases.length;
    this.table = tableTexture(materials);
    const samples = lobeSamples(materials);
    this.envUniforms = environmentUniforms(environment, 0).values;
    const uniforms: Record<string, THREE.IUniform> = {
      ...this.envUniforms,
      ...shadowUniforms,
      uTable: { value: this.table },
      uDiffuse: { value: bases.map((b) => new THREE.Vector3(...b.diffuse)) },
      uThetaMax: { value: model.thetaMaxRad },
      uF0: { value: model.f0 },
      uBasis: { value: -1 },
      uLightPos: { value: new THREE.Vector3() },
      uLightIntensity: { value: new THREE.Vector3(1, 1, 1) },
      uLightAxis: { value: new THREE.Vector3(0, 0, -1) },
      uFalloffExp: { value: 0 },
      uEnvLobe: { value: samples.lobe },
      uEnvT: { value: samples.table },
      uSunIrradiance: { value: new THREE.Vector3() },
      uExposure: { value: 1 },
      uPalette: { value: kPalette.map((c) => new THREE.Vector3(...c)) },
    };
    this.material = new THREE.ShaderMaterial({
      glslVersion: THREE.GLSL3,
      defines: {
        NUM_BASES: bases.length,
        NUM_BINS: model.numBins,
        FRESNEL_SCHLICK: model.fresnel === 'schlick' ? 1 : 0,
        SHADOWING_VCAVITY: model.shadowing === 'v-cavity' ? 1 : 0,
        ENV_U: kEnvU,
        ENV_PHI: kEnvPhi,
        VIEW: 0,
        LIGHT_ENV: 0,
        ...environmentDefines(environment),
      },
      uniforms,
      vertexShader: kVertexShader,
      fragmentShader: kBrdfGlsl + kEnvironmentGlsl + kShadowGlsl + kSrgbGlsl + kFragmentMain,
      side: THREE.FrontSide, // back faces: backFaceMaterial()
    });
    this.setEnvironment(environment, 0);
  }

  private get u(): Record<string, THREE.IUniform> {
    return this.material.uniforms;
  }

  setView(view: ViewName) {
    const code = viewCode(view, this.numBases);
    updateDefines(this.material, { VIEW: code.view });
    this.u.uBasis.value = code.basis;
  }

  // A point light at `position` (world) of radiant intensity `intensity` (linear RGB); with
  // `falloffExponent` > 0 its beam falls off as cos^p about `axis` (the flash's).
  setPointLight(position: THREE.Vector3, intensity: THREE.Vector3, axis: THREE.Vector3 | null, falloffExponent: number) {
    updateDefines(this.material, { LIGHT_ENV: 0 });
    this.u.uLightPos.value.copy(position);
    this.u.uLightIntensity.value.copy(intensity);
    if (axis) this.u.uLightAxis.value.copy(axis).normalize();
    this.u.uFalloffExp.value = axis ? falloffExponent : 0;
  }

  useEnvironment() {
    updateDefines(this.material, { LIGHT_ENV: 1 });
  }

  setEnvironment(env: Environment, rotationDeg: number) {
    const e = environmentUniforms(env, rotationDeg);
    updateDefines(this.material, environmentDefines(env));
    for (const [key, uniform] of Object.entries(e.values)) this.envUniforms[key].value = uniform.value;
    this.u.uSunIrradiance.value.copy(e.sunIrradiance);
  }

  setExposure(ev: number) {
    this.u.uExposure.value = Math.pow(2, ev);
  }

  dispose() {
    this.table.dispose();
    this.material.dispose();
  }
}
