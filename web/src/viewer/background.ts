// What is behind the object: the environment itself (with the sun's disc) when it lights the
// object, a flat grey otherwise. A screen-covering triangle drawn first, at the far plane.

import * as THREE from 'three';
import { environmentDefines, kEnvironmentGlsl, updateDefines } from './environment_glsl';
import type { Environment } from './environments';
import { kSrgbGlsl } from './brdf_material';

// Display colour behind the object under the point light and the flash (sRGB, 0..1).
export const kFlatBackground: [number, number, number] = [0.13, 0.135, 0.145];

const kVertex = /* glsl */ `
out vec2 vNdc;
void main() {
  vNdc = position.xy;
  gl_Position = vec4(position.xy, 1.0, 1.0);
}
`;

const kFragment = /* glsl */ `
layout(location = 0) out highp vec4 fragColor;
in vec2 vNdc;
uniform bool uShowEnv;
uniform vec3 uFlatColor;
uniform mat4 uWorldFromClip;
uniform float uExposure;
void main() {
  if (!uShowEnv) {
    fragColor = vec4(uFlatColor, 1.0);
    return;
  }
  vec4 p = uWorldFromClip * vec4(vNdc, 1.0, 1.0);
  vec3 d = normalize(p.xyz / p.w - cameraPosition);
  fragColor = vec4(srgbEncode(envBackground(uEnvFromWorld * d) * uExposure), 1.0);
}
`;

export class Background {
  readonly mesh: THREE.Mesh;
  private readonly material: THREE.ShaderMaterial;

  // `envUniforms` and `exposure` are the BRDF material's, so both show the same environment.
  constructor(envUniforms: Record<string, THREE.IUniform>, exposure: THREE.IUniform, environment: Environment) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.Float32BufferAttribute([-1, -1, 0, 3, -1, 0, -1, 3, 0], 3));
    this.material = new THREE.ShaderMaterial({
      glslVersion: THREE.GLSL3,
      defines: environmentDefines(environment),
      uniforms: {
        ...envUniforms,
        uExposure: exposure,
        uShowEnv: { value: false },
        uFlatColor: { value: new THREE.Vector3(...kFlatBackground) },
        uWorldFromClip: { value: new THREE.Matrix4() },
      },
      vertexShader: kVertex,
      fragmentShader: kEnvironmentGlsl + kSrgbGlsl + kFragment,
      depthTest: false,
      depthWrite: false,
    });
    this.mesh = new THREE.Mesh(geometry, this.material);
    this.mesh.frustumCulled = false;
    this.mesh.renderOrder = -1;
  }

  // The uniforms follow the BRDF material's; the defines are set here.
  setEnvironment(env: Environment) {
    updateDefines(this.material, environmentDefines(env));
  }

  showEnvironment(on: boolean) {
    this.material.uniforms.uShowEnv.value = on;
  }

  // Call before each render: the view ray of every pixel follows the camera.
  update(camera: THREE.PerspectiveCamera) {
    this.material.uniforms.uWorldFromClip.value.multiplyMatrices(camera.matrixWorld, camera.projectionMatrixInverse);
  }

  dispose() {
    this.mesh.geometry.dispose();
    this.material.dispose();
  }
}
