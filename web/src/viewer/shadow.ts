// Shadows of the point light (and of the flash): one depth map from a perspective camera at the
// light aimed at the object's bounding sphere, which a light outside the sphere always sees
// whole. The exporter's renders shadow with rays (common/render/render.cc); this is their
// raster counterpart. 3 x 3 percentage-closer filtering softens the texel edges.

import * as THREE from 'three';

export const kShadowGlsl = /* glsl */ `
uniform bool uShadowOn;
uniform sampler2D uShadowMap;    // depth of the light's view
uniform mat4 uShadowViewProj;    // world -> the light camera's clip space
uniform mat4 uShadowView;        // world -> the light camera's view space
uniform vec2 uShadowNearFar;
uniform float uShadowBias;       // world units, along the view ray of the light
uniform float uShadowNormalOffset;

float lightViewDepth(float depth) {
  float n = uShadowNearFar.x, f = uShadowNearFar.y;
  return -(n * f) / ((f - n) * depth - f);
}

// Fraction of the 3 x 3 neighbourhood of posW's texel that sees the light.
float shadowVisibility(vec3 posW, vec3 geomNormal) {
  if (!uShadowOn) return 1.0;
  vec3 p = posW + geomNormal * uShadowNormalOffset;
  vec4 clip = uShadowViewProj * vec4(p, 1.0);
  vec2 uv = clip.xy / clip.w * 0.5 + 0.5;
  if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) return 1.0;
  float depth = -(uShadowView * vec4(p, 1.0)).z - uShadowBias;
  vec2 texel = 1.0 / vec2(textureSize(uShadowMap, 0));
  float lit = 0.0;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      float occluder = lightViewDepth(texture(uShadowMap, uv + vec2(dx, dy) * texel).r);
      lit += depth <= occluder ? 1.0 : 0.0;
    }
  }
  return lit / 9.0;
}
`;

// Objects that cast shadows enable this layer (besides 0, which the viewer's camera sees).
export const kShadowLayer = 1;

export class ShadowMap {
  readonly uniforms: Record<string, THREE.IUniform>;
  private readonly target: THREE.WebGLRenderTarget;
  private readonly camera = new THREE.PerspectiveCamera();
  private readonly depthMaterial = new THREE.MeshBasicMaterial({ colorWrite: false, side: THREE.DoubleSide });

  constructor(private readonly size = 1024) {
    this.target = new THREE.WebGLRenderTarget(size, size, {
      depthTexture: new THREE.DepthTexture(size, size, THREE.UnsignedIntType),
      depthBuffer: true,
    });
    this.uniforms = {
      uShadowOn: { value: false },
      uShadowMap: { value: this.target.depthTexture },
      uShadowViewProj: { value: new THREE.Matrix4() },
      uShadowView: { value: new THREE.Matrix4() },
      uShadowNearFar: { value: new THREE.Vector2(0.1, 1) },
      uShadowBias: { value: 0 },
      uShadowNormalOffset: { value: 0 },
    };
  }

  // Renders the depth of what `scene` has on kShadowLayer, seen from the light at `lightPos`
  // (world), the object inside the sphere (center, radius). Returns false (shadows off) when
  // the light is inside the sphere.
  update(
    renderer: THREE.WebGLRenderer,
    scene: THREE.Scene,
    lightPos: THREE.Vector3,
    center: THREE.Vector3,
    radius: number,
  ): boolean {
    const r = radius * 1.05;
    const d = lightPos.distanceTo(center);
    if (d <= r * 1.01) {
      this.uniforms.uShadowOn.value = false;
      return false;
    }
    const cam = this.camera;
    cam.layers.set(kShadowLayer);
    cam.fov = (2 * Math.asin(r / d) * 180) / Math.PI;
    cam.aspect = 1;
    cam.near = Math.max(d - r, d * 1e-3);
    cam.far = d + r;
    cam.position.copy(lightPos);
    cam.up.set(0, 1, 0);
    if (Math.abs(lightPos.clone().sub(center).normalize().y) > 0.99) cam.up.set(0, 0, 1);
    cam.lookAt(center);
    cam.updateProjectionMatrix();
    cam.updateMatrixWorld();

    const previousTarget = renderer.getRenderTarget();
    const previousOverride = scene.overrideMaterial;
    scene.overrideMaterial = this.depthMaterial;
    renderer.setRenderTarget(this.target);
    renderer.clear();
    renderer.render(scene, cam);
    renderer.setRenderTarget(previousTarget);
    scene.overrideMaterial = previousOverride;

    // A texel's footprint at the object, for the biases: about 1.5 texels each.
    const texelWorld = (2 * r * d) / Math.sqrt(d * d - r * r) / this.size;
    const u = this.uniforms;
    u.uShadowOn.value = true;
    u.uShadowView.value.copy(cam.matrixWorldInverse);
    u.uShadowViewProj.value.multiplyMatrices(cam.projectionMatrix, cam.matrixWorldInverse);
    u.uShadowNearFar.value.set(cam.near, cam.far);
    u.uShadowBias.value = 1.5 * texelWorld;
    u.uShadowNormalOffset.value = 1.5 * texelWorld;
    return true;
  }

  disable() {
    this.uniforms.uShadowOn.value = false;
  }

  dispose() {
    this.target.depthTexture?.dispose();
    this.target.dispose();
    this.depthMaterial.dispose();
  }
}
