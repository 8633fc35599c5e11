// GLSL of the procedural environments (environments.ts): the smooth part's radiance, its SH
// irradiance, and the background. Directions here are in the environment frame (+y up). The
// define NUM_SOFT (environmentDefines) is the environment's number of soft lights: a constant
// loop bound, which software rasterisers run several times faster than a uniform one.

import * as THREE from 'three';
import {
  directionOf, irradianceSh, kMaxSoftLights, sunIrradiance, type Environment,
} from './environments';

export const kEnvironmentGlsl = /* glsl */ `
uniform vec3 uEnvZenith;
uniform vec3 uEnvHorizon;
uniform vec3 uEnvGround;
uniform float uEnvPower;
uniform vec3 uSoftDir[${kMaxSoftLights}];
uniform vec3 uSoftRadiance[${kMaxSoftLights}];
uniform vec2 uSoftCos[${kMaxSoftLights}];  // cos(outer), cos(inner)
uniform vec3 uSh[9];                       // irradiance SH of the smooth part
uniform vec3 uSunDirEnv;                   // unit, environment frame
uniform vec3 uSunRadiance;                 // disc radiance (0 without a sun)
uniform float uSunCos;                     // cos of the disc's angular radius
uniform mat3 uEnvFromWorld;                // rotation of the environment about +y

vec3 envSmooth(vec3 d) {
  vec3 c = d.y > 0.0 ? mix(uEnvHorizon, uEnvZenith, pow(d.y, uEnvPower)) : uEnvGround;
  for (int s = 0; s < NUM_SOFT; ++s) {
    c += smoothstep(uSoftCos[s].x, uSoftCos[s].y, dot(d, uSoftDir[s])) * uSoftRadiance[s];
  }
  return c;
}

vec3 envIrradiance(vec3 n) {
  vec3 e = uSh[0] * 0.282095
      + 0.488603 * (uSh[1] * n.y + uSh[2] * n.z + uSh[3] * n.x)
      + 1.092548 * (uSh[4] * n.x * n.y + uSh[5] * n.y * n.z + uSh[7] * n.x * n.z)
      + uSh[6] * 0.315392 * (3.0 * n.z * n.z - 1.0)
      + uSh[8] * 0.546274 * (n.x * n.x - n.y * n.y);
  return max(e, vec3(0.0));
}

// What a camera sees: the smooth part plus the sun's disc.
vec3 envBackground(vec3 d) {
  return dot(d, uSunDirEnv) > uSunCos ? uSunRadiance : envSmooth(d);
}
`;

export function environmentDefines(env: Environment): Record<string, number> {
  return { NUM_SOFT: env.softLights.length };
}

// Sets `defines` on `material`, recompiling only when one changed (three caches the programs).
export function updateDefines(material: THREE.ShaderMaterial, defines: Record<string, number>) {
  const current = material.defines as Record<string, number>;
  for (const [name, value] of Object.entries(defines)) {
    if (current[name] === value) continue;
    current[name] = value;
    material.needsUpdate = true;
  }
}

// Uniform values for one environment; `rotationDeg` turns it about +y.
export interface EnvironmentUniforms {
  values: Record<string, THREE.IUniform>;
  sunIrradiance: THREE.Vector3; // at normal incidence; 0 without a sun
}

// SH projection per environment (a few ms each); rotation does not change it.
const shCache = new Map<string, THREE.Vector3[]>();
function cachedSh(env: Environment): THREE.Vector3[] {
  let sh = shCache.get(env.name);
  if (!sh) {
    sh = irradianceSh(env).map((c) => new THREE.Vector3(c[0], c[1], c[2]));
    shCache.set(env.name, sh);
  }
  return sh;
}

export function environmentUniforms(env: Environment, rotationDeg: number): EnvironmentUniforms {
  const rad = (deg: number) => (deg * Math.PI) / 180;
  const v3 = (v: number[]) => new THREE.Vector3(v[0], v[1], v[2]);
  const soft = env.softLights;
  const pad = <T>(list: T[], fill: T) => [...list, ...Array(kMaxSoftLights - list.length).fill(fill)];
  const envFromWorld = new THREE.Matrix3().setFromMatrix4(new THREE.Matrix4().makeRotationY(-rad(rotationDeg)));
  const sunDirEnv = env.sun ? v3(directionOf(env.sun.elevationDeg, env.sun.azimuthDeg)) : new THREE.Vector3(0, 1, 0);
  return {
    values: {
      uEnvZenith: { value: v3(env.zenith) },
      uEnvHorizon: { value: v3(env.horizon) },
      uEnvGround: { value: v3(env.ground) },
      uEnvPower: { value: env.power },
      uSoftDir: { value: pad(soft.map((s) => v3(directionOf(s.elevationDeg, s.azimuthDeg))), new THREE.Vector3()) },
      uSoftRadiance: { value: pad(soft.map((s) => v3(s.radiance)), new THREE.Vector3()) },
      uSoftCos: {
        value: pad(
          soft.map((s) => new THREE.Vector2(Math.cos(rad(s.outerDeg)), Math.cos(rad(s.innerDeg)))),
          new THREE.Vector2(2, 2),
        ),
      },
      uSh: { value: cachedSh(env) },
      uSunDirEnv: { value: sunDirEnv },
      uSunRadiance: { value: env.sun ? v3(env.sun.radiance) : new THREE.Vector3() },
      uSunCos: { value: env.sun ? Math.cos(rad(env.sun.radiusDeg)) : 2 },
      uEnvFromWorld: { value: envFromWorld },
    },
    sunIrradiance: env.sun ? v3(sunIrradiance(env.sun)) : new THREE.Vector3(),
  };
}
