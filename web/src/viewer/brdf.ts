// A line-by-line port of common/brdf/brdf.cc's evaluation (MakeBrdfAngles, LookupSpecular,
// Shadowing, FresnelRatio, EvalBasis, EvalMixture). The shader (brdf_glsl.ts) mirrors these
// functions; this port is what the CPU side and the tests compare it with.

import type { Basis, LobeModel, Vec3 } from './native_model';

export interface BrdfAngles {
  cosI: number; // n . i, > 0
  cosO: number; // n . o, > 0
  cosH: number; // n . h
  cosD: number; // i . h = o . h
  thetaH: number; // radians
}

const dot = (a: Vec3, b: Vec3) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const clamp = (x: number, lo: number, hi: number) => Math.min(hi, Math.max(lo, x));

// Continuous bin coordinate of theta_h: (N-1) sqrt(theta_h / theta_max).
export function binCoordinate(model: LobeModel, thetaH: number): number {
  return (model.numBins - 1) * Math.sqrt(Math.max(0, thetaH) / model.thetaMaxRad);
}

// null when i or o is below the surface or within minCos of grazing, as brdf.cc.
export function makeBrdfAngles(n: Vec3, toLight: Vec3, toViewer: Vec3, minCos = 1e-4): BrdfAngles | null {
  const cosI = dot(n, toLight);
  const cosO = dot(n, toViewer);
  if (cosI <= minCos || cosO <= minCos) return null;
  const sum: Vec3 = [toLight[0] + toViewer[0], toLight[1] + toViewer[1], toLight[2] + toViewer[2]];
  const norm = Math.hypot(...sum);
  if (norm < 1e-12) return null;
  const h: Vec3 = [sum[0] / norm, sum[1] / norm, sum[2] / norm];
  const cosH = clamp(dot(n, h), -1, 1);
  return { cosI, cosO, cosH, cosD: clamp(dot(toLight, h), 0, 1), thetaH: Math.acos(cosH) };
}

// T(theta_h), linear in the bin coordinate; 0 beyond theta_max.
export function lookupSpecular(basis: Basis, model: LobeModel, thetaH: number): Vec3 {
  if (thetaH > model.thetaMaxRad) return [0, 0, 0];
  const x = binCoordinate(model, thetaH);
  const k = Math.min(Math.floor(x), model.numBins - 2);
  const t = clamp(x - k, 0, 1);
  const s = basis.specular;
  return [0, 1, 2].map((c) => (1 - t) * s[3 * k + c] + t * s[3 * (k + 1) + c]) as Vec3;
}

export function shadowing(model: LobeModel, a: BrdfAngles): number {
  if (model.shadowing === 'none') return 1;
  if (a.cosD <= 0) return 0;
  const g = (2 * a.cosH) / a.cosD;
  return clamp(Math.min(g * a.cosO, g * a.cosI), 0, 1);
}

export function fresnelRatio(model: LobeModel, cosD: number): number {
  if (model.fresnel === 'none') return 1;
  const m = 1 - clamp(cosD, 0, 1);
  return (model.f0 + (1 - model.f0) * m ** 5) / model.f0;
}

// f_b(i, o) in 1/sr; `specularOnly` drops rho_d / pi (the viewer's specular view).
export function evalBasis(basis: Basis, model: LobeModel, a: BrdfAngles, specularOnly = false): Vec3 {
  const f = (specularOnly ? [0, 0, 0] : basis.diffuse.map((v) => v / Math.PI)) as Vec3;
  const t = lookupSpecular(basis, model, a.thetaH);
  if (t.some((v) => v > 0)) {
    const scale = (shadowing(model, a) * fresnelRatio(model, a.cosD)) / (4 * a.cosI * a.cosO);
    for (let c = 0; c < 3; ++c) f[c] += t[c] * scale;
  }
  return f;
}

export function evalMixture(
  bases: Basis[],
  model: LobeModel,
  weights: ArrayLike<number>,
  a: BrdfAngles,
  specularOnly = false,
): Vec3 {
  const f: Vec3 = [0, 0, 0];
  const n = Math.min(bases.length, weights.length);
  for (let b = 0; b < n; ++b) {
    if (!(weights[b] > 0)) continue;
    const fb = evalBasis(bases[b], model, a, specularOnly);
    for (let c = 0; c < 3; ++c) f[c] += weights[b] * fb[c];
  }
  return f;
}
