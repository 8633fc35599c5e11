// Evaluates the shader's BRDF (brdf_glsl.ts) on the GPU for given (n, i, o, weights), so that
// tests can hold it against brdf.ts, the port of common/brdf/brdf.cc. One fragment per case
// and part, into a float render target (WebGL2 + EXT_color_buffer_float).

import * as THREE from 'three';
import { kBrdfGlsl } from './brdf_glsl';
import type { Materials, Vec3 } from './native_model';

export interface BrdfCase {
  n: Vec3; // unit shading normal
  i: Vec3; // unit, toward the light
  o: Vec3; // unit, toward the viewer
  weights: number[]; // one per basis
}

export interface BrdfProbeResult {
  valid: boolean; // false where brdf.cc's MakeBrdfAngles rejects the configuration
  diffuse: Vec3; // sum_b w_b rho_b / pi (1/sr)
  specular: Vec3; // sum_b w_b T_b G F / (4 cos_i cos_o) (1/sr)
}

const kFragment = /* glsl */ `
layout(location = 0) out highp vec4 fragColor;
uniform sampler2D uCases;  // column c: rows n, i, o, weights 0-3, weights 4-7
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  vec3 n = texelFetch(uCases, ivec2(p.x, 0), 0).xyz;
  vec3 i = texelFetch(uCases, ivec2(p.x, 1), 0).xyz;
  vec3 o = texelFetch(uCases, ivec2(p.x, 2), 0).xyz;
  vec4 w0 = texelFetch(uCases, ivec2(p.x, 3), 0);
  vec4 w1 = texelFetch(uCases, ivec2(p.x, 4), 0);
  float w[NUM_BASES];
  for (int b = 0; b < NUM_BASES; ++b) w[b] = b < 4 ? w0[b] : w1[b - 4];
  Angles a;
  if (!makeAngles(n, i, o, a)) {
    fragColor = vec4(0.0);
    return;
  }
  vec3 fd, fs;
  evalMixture(a, w, fd, fs);
  fragColor = vec4(p.y == 0 ? fd : fs, 1.0);
}
`;

export function probeBrdf(materials: Materials, cases: BrdfCase[]): BrdfProbeResult[] {
  const { model, bases } = materials;
  const k = cases.length;
  const input = new Float32Array(4 * k * 5);
  cases.forEach((c, x) => {
    const put = (row: number, v: number[]) => v.forEach((value, j) => (input[4 * (row * k + x) + j] = value));
    put(0, c.n);
    put(1, c.i);
    put(2, c.o);
    put(3, c.weights.slice(0, 4));
    put(4, c.weights.slice(4, 8));
  });
  const casesTex = new THREE.DataTexture(input, k, 5, THREE.RGBAFormat, THREE.FloatType);
  casesTex.needsUpdate = true;
  const table = new Float32Array(4 * model.numBins * bases.length);
  bases.forEach((basis, b) => {
    for (let j = 0; j < model.numBins; ++j) {
      for (let c = 0; c < 3; ++c) table[4 * (b * model.numBins + j) + c] = basis.specular[3 * j + c];
    }
  });
  const tableTex = new THREE.DataTexture(table, model.numBins, bases.length, THREE.RGBAFormat, THREE.FloatType);
  tableTex.needsUpdate = true;

  const material = new THREE.ShaderMaterial({
    glslVersion: THREE.GLSL3,
    defines: {
      NUM_BASES: bases.length,
      NUM_BINS: model.numBins,
      FRESNEL_SCHLICK: model.fresnel === 'schlick' ? 1 : 0,
      SHADOWING_VCAVITY: model.shadowing === 'v-cavity' ? 1 : 0,
    },
    uniforms: {
      uCases: { value: casesTex },
      uTable: { value: tableTex },
      uDiffuse: { value: bases.map((b) => new THREE.Vector3(...b.diffuse)) },
      uThetaMax: { value: model.thetaMaxRad },
      uF0: { value: model.f0 },
    },
    vertexShader: 'void main() { gl_Position = vec4(position.xy, 0.0, 1.0); }',
    fragmentShader: kBrdfGlsl + kFragment,
  });
  const quad = new THREE.Mesh(new THREE.PlaneGeometry(2, 2), material);
  quad.frustumCulled = false;
  const scene = new THREE.Scene();
  scene.add(quad);
  const renderer = new THREE.WebGLRenderer({ canvas: document.createElement('canvas') });
  const target = new THREE.WebGLRenderTarget(k, 2, { type: THREE.FloatType, depthBuffer: false });
  const out = new Float32Array(4 * k * 2);
  try {
    renderer.setRenderTarget(target);
    renderer.render(scene, new THREE.Camera());
    renderer.readRenderTargetPixels(target, 0, 0, k, 2, out);
  } finally {
    renderer.setRenderTarget(null);
    [target, casesTex, tableTex, material, quad.geometry].forEach((r) => r.dispose());
    renderer.dispose();
  }
  const rgb = (row: number, x: number): Vec3 => [0, 1, 2].map((c) => out[4 * (row * k + x) + c]) as Vec3;
  return cases.map((_, x) => ({ valid: out[4 * x + 3] > 0.5, diffuse: rgb(0, x), specular: rgb(1, x) }));
}
