// Procedural environments for relighting. Each is a smooth radiance function over directions
// (a sky gradient plus up to three soft disc lights) and an optional sun. The shader lights a
// point with (environment_glsl.ts):
// - diffuse: rho_d / pi times the irradiance of the smooth part, from its order-2 spherical
//   harmonics (Ramamoorthi and Hanrahan; against brute-force integration: within 1% for the
//   skies, within 4% of the brightest irradiance for the studio's compact lights);
// - specular: the tabulated lobe integrated over the smooth part by lobe-shaped samples
//   (brdf_material.ts);
// - the sun: a directional light through the full BRDF (its 6-degree disc is narrower than the
//   lobes the fit produces, so a single direction is faithful and free of sampling noise).
// Directions are in the environment frame: +y up (the object's up), azimuth 0 toward +z (the
// viewer's default side), azimuth +90 toward +x.

import type { Vec3 } from './native_model';

export interface SoftLight {
  elevationDeg: number;
  azimuthDeg: number;
  radiance: Vec3; // linear RGB inside the inner radius
  innerDeg: number; // full radiance within this angle of the centre
  outerDeg: number; // falls smoothly to 0 at this angle
}

export interface Sun {
  elevationDeg: number;
  azimuthDeg: number;
  radiance: Vec3; // of the disc, linear RGB
  radiusDeg: number; // angular radius of the disc
}

export interface Environment {
  name: string; // identifier for setEnvironment
  label: string; // shown on the button
  zenith: Vec3; // sky radiance straight up
  horizon: Vec3; // sky radiance at the horizon
  ground: Vec3; // radiance below the horizon
  // The sky is mix(horizon, zenith, (d.y)^power) above the horizon.
  power: number;
  softLights: SoftLight[]; // at most kMaxSoftLights
  sun: Sun | null;
}

export const kMaxSoftLights = 3;

export const kEnvironments: readonly Environment[] = [
  {
    name: 'studio',
    label: 'Studio',
    zenith: [0.1, 0.1, 0.11],
    horizon: [0.05, 0.05, 0.055],
    ground: [0.02, 0.02, 0.02],
    power: 1,
    softLights: [
      // key left of the camera, fill right, rim behind
      { elevationDeg: 35, azimuthDeg: -40, radiance: [6, 5.8, 5.5], innerDeg: 12, outerDeg: 22 },
      { elevationDeg: 15, azimuthDeg: 65, radiance: [1.0, 1.05, 1.15], innerDeg: 20, outerDeg: 35 },
      { elevationDeg: 30, azimuthDeg: 180, radiance: [5, 5, 5], innerDeg: 6, outerDeg: 14 },
    ],
    sun: null,
  },
  {
    // common/render/sky.h's sky, the one the exporter's renders/sky.png uses.
    name: 'sky',
    label: 'Sky',
    zenith: [0.25, 0.45, 0.9],
    horizon: [0.9, 0.9, 0.95],
    ground: [0.2, 0.18, 0.16],
    power: 0.5,
    softLights: [],
    sun: { elevationDeg: 40, azimuthDeg: 30, radiance: [40, 38, 34], radiusDeg: 6 },
  },
  {
    // CIE overcast sky: L(theta) = L_z (1 + 2 cos theta) / 3.
    name: 'overcast',
    label: 'Overcast',
    zenith: [0.95, 0.95, 1.0],
    horizon: [0.317, 0.317, 0.333],
    ground: [0.12, 0.11, 0.1],
    power: 1,
    softLights: [],
    sun: null,
  },
  {
    // pbrt's white furnace: the same radiance from everywhere, so that the object shows its
    // directional albedo (an energy-conserving basis never exceeds the furnace's radiance).
    name: 'furnace',
    label: 'Furnace',
    zenith: [0.8, 0.8, 0.8],
    horizon: [0.8, 0.8, 0.8],
    ground: [0.8, 0.8, 0.8],
    power: 1,
    softLights: [],
    sun: null,
  },
];

export function findEnvironment(name: string): Environment {
  const env = kEnvironments.find((e) => e.name === name);
  if (!env) {
    throw new Error(`unknown environment "${name}"; one of ${kEnvironments.map((e) => e.name).join(', ')}`);
  }
  return env;
}

export function directionOf(elevationDeg: number, azimuthDeg: number): Vec3 {
  const e = (elevationDeg * Math.PI) / 180;
  const a = (azimuthDeg * Math.PI) / 180;
  return [Math.cos(e) * Math.sin(a), Math.sin(e), Math.cos(e) * Math.cos(a)];
}

function smoothstep(e0: number, e1: number, x: number): number {
  const t = Math.min(1, Math.max(0, (x - e0) / (e1 - e0)));
  return t * t * (3 - 2 * t);
}

// Radiance of the smooth part (everything but the sun) along unit direction d; the shader's
// envSmooth() computes the same.
export function smoothRadiance(env: Environment, d: Vec3): Vec3 {
  let c: Vec3;
  if (d[1] > 0) {
    const t = Math.pow(d[1], env.power);
    c = [0, 1, 2].map((k) => (1 - t) * env.horizon[k] + t * env.zenith[k]) as Vec3;
  } else {
    c = [...env.ground];
  }
  for (const s of env.softLights) {
    const dir = directionOf(s.elevationDeg, s.azimuthDeg);
    const cos = d[0] * dir[0] + d[1] * dir[1] + d[2] * dir[2];
    const w = smoothstep(Math.cos((s.outerDeg * Math.PI) / 180), Math.cos((s.innerDeg * Math.PI) / 180), cos);
    for (let k = 0; k < 3; ++k) c[k] += w * s.radiance[k];
  }
  return c;
}

// The real spherical harmonics up to l = 2 at unit d, in the order the shader uses.
export function shBasis(d: Vec3): number[] {
  const [x, y, z] = d;
  return [
    0.282095,
    0.488603 * y, 0.488603 * z, 0.488603 * x,
    1.092548 * x * y, 1.092548 * y * z, 0.315392 * (3 * z * z - 1), 1.092548 * x * z, 0.546274 * (x * x - y * y),
  ];
}

// Irradiance coefficients: the smooth part's SH projection times the cosine lobe's A_l
// (pi, 2pi/3, pi/4), so that E(n) = sum_j coeff_j Y_j(n). Midpoint rule on a theta-phi grid.
export function irradianceSh(env: Environment, rows = 96): Vec3[] {
  const coeff: Vec3[] = Array.from({ length: 9 }, () => [0, 0, 0] as Vec3);
  const cols = 2 * rows;
  const a1 = (2 * Math.PI) / 3;
  const a2 = Math.PI / 4;
  const band = [Math.PI, a1, a1, a1, a2, a2, a2, a2, a2];
  for (let r = 0; r < rows; ++r) {
    const theta = ((r + 0.5) / rows) * Math.PI;
    const dOmega = (Math.PI / rows) * ((2 * Math.PI) / cols) * Math.sin(theta);
    for (let c = 0; c < cols; ++c) {
      const phi = ((c + 0.5) / cols) * 2 * Math.PI;
      const d: Vec3 = [Math.sin(theta) * Math.cos(phi), Math.cos(theta), Math.sin(theta) * Math.sin(phi)];
      const L = smoothRadiance(env, d);
      const y = shBasis(d);
      for (let j = 0; j < 9; ++j) for (let k = 0; k < 3; ++k) coeff[j][k] += L[k] * y[j] * dOmega * band[j];
    }
  }
  return coeff;
}

// Irradiance at normal n from the SH coefficients (what the shader evaluates), clamped at 0.
export function shIrradiance(coeff: Vec3[], n: Vec3): Vec3 {
  const y = shBasis(n);
  const e: Vec3 = [0, 0, 0];
  for (let j = 0; j < 9; ++j) for (let k = 0; k < 3; ++k) e[k] += coeff[j][k] * y[j];
  return e.map((v) => Math.max(0, v)) as Vec3;
}

// Sun irradiance at normal incidence: disc radiance times its solid angle 2 pi (1 - cos r).
export function sunIrradiance(sun: Sun): Vec3 {
  const omega = 2 * Math.PI * (1 - Math.cos((sun.radiusDeg * Math.PI) / 180));
  return sun.radiance.map((v) => v * omega) as Vec3;
}
