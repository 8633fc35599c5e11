// The relightable viewer of a native model: the mesh with BrdfMaterial, a point light the
// person drags around the object, the flash at the camera, or a procedural environment.
//
// World frame: the model's frame turned upright (+y = the photos' up, photos_up.ts; the first
// photo's side toward +z) and centred on the bounding sphere; units stay the model's, so that the
// flash's offset and r^2 keep their meaning. Renders happen on demand, never in a busy loop.
//
// The files of src/viewer/:
//   native_model.ts, ply.ts   readers of mesh.ply, materials.json, images.txt, flash.json
//   photos_up.ts              the object's up from the photos (the glb export's rule)
//   brdf.ts                   port of common/brdf/brdf.cc (the reference the shader is tested on)
//   brdf_glsl.ts              the same BRDF in GLSL; brdf_probe.ts evaluates it for tests
//   brdf_material.ts          the ShaderMaterial: views, point light, environment lighting
//   environments.ts, environment_glsl.ts   the procedural environments, CPU and GLSL sides
//   shadow.ts, background.ts, light_drag.ts   point-light shadows, backdrop, light drags
//   controls.ts               mountViewer: canvas plus control bar
// What is exact and what is not: point light and flash evaluate the model exactly as
// common/render does (shadows from a depth map instead of rays); environments take the diffuse
// part from SH irradiance and the specular part from 48 lobe-shaped samples per pixel, without
// shadows; nothing renders interreflections, as neither does common/render.

import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import { Background } from './background';
import { BrdfMaterial, kViewNames, viewCode, type ViewName } from './brdf_material';
import { findEnvironment, kEnvironments } from './environments';
import type { NativeModel, Vec3 } from './native_model';
import { listenForLightDrags } from './light_drag';
import { kShadowLayer, ShadowMap } from './shadow';

export type LightMode = 'point' | 'flash' | 'environment';
export type { ViewName } from './brdf_material';

export interface ViewerState {
  lightMode: LightMode;
  environment: string;
  environmentRotationDeg: number;
  view: ViewName;
  exposureEv: number;
  shadows: boolean;
  dragMovesLight: boolean;
  lightPosition: Vec3; // world; the flash's when lightMode is 'flash'
  lightIntensity: Vec3; // radiant intensity of the point light or the flash, linear RGB
  cameraPosition: Vec3; // world
  target: Vec3; // world, what the camera orbits
}

export interface FrameTiming {
  medianMs: number;
  renderer: string; // the WebGL renderer string (unmasked when the browser allows)
}

export interface ProjectedVertex {
  x: number; // drawing-buffer pixels from the left edge
  y: number; // from the top edge
  facing: number; // cos(shading normal, direction to the camera)
  positionInWorld: Vec3;
  normalInWorld: Vec3; // unit
}

export interface Pixels {
  width: number;
  height: number;
  pixels: Uint8Array; // RGBA8, rows top first
}

// A white Lambertian facing the point light (at its default distance) or the flash (with the
// camera at its default distance) shows this radiance at EV 0, whatever the model's scale.
const kWhiteRadiance = 0.8;
const kFovDeg = 35;
// Seen through holes in the mesh: the inside of the object (display value).
const kBackFaceColor = new THREE.Color(0.06, 0.06, 0.07);
// While the person drags, frames slower than this at rest render at half resolution.
const kSlowFrameMs = 50;
const kLightDistanceRadii = 3;

// Rotation taking the model frame to the upright world frame (see the file comment).
function uprightRotation(model: NativeModel): THREE.Matrix4 {
  const up = new THREE.Vector3(...model.upInModel).normalize();
  const side = model.cameras.length
    ? new THREE.Vector3(...model.cameras[0].centerInWorld).sub(new THREE.Vector3(...model.center))
    : new THREE.Vector3();
  side.addScaledVector(up, -side.dot(up));
  if (side.lengthSq() < 1e-12) side.set(1, 0, 0).addScaledVector(up, -up.x);
  if (side.lengthSq() < 1e-12) side.set(0, 1, 0).addScaledVector(up, -up.y);
  side.normalize();
  const x = new THREE.Vector3().crossVectors(up, side);
  return new THREE.Matrix4().makeBasis(x, up, side).transpose();
}

function objectGeometry(model: NativeModel): THREE.BufferGeometry {
  const { mesh } = model;
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.BufferAttribute(mesh.positions, 3));
  geometry.setAttribute('normal', new THREE.BufferAttribute(mesh.normals, 3));
  const nw = mesh.weights.length / mesh.numVertices;
  const packs = model.materials.bases.length > 4 ? 2 : 1;
  for (let p = 0; p < packs; ++p) {
    const packed = new Float32Array(4 * mesh.numVertices);
    for (let v = 0; v < mesh.numVertices; ++v) {
      for (let c = 0; c < 4 && 4 * p + c < nw; ++c) packed[4 * v + c] = mesh.weights[nw * v + 4 * p + c];
    }
    geometry.setAttribute(`weights${p}`, new THREE.BufferAttribute(packed, 4));
  }
  geometry.setIndex(new THREE.BufferAttribute(mesh.indices, 1));
  geometry.boundingSphere = new THREE.Sphere(new THREE.Vector3(...model.center), model.radius);
  return geometry;
}

export class Viewer {
  readonly model: NativeModel;
  readonly canvas: HTMLCanvasElement;
  private readonly renderer: THREE.WebGLRenderer;
  private readonly scene = new THREE.Scene();
  private readonly camera: THREE.PerspectiveCamera;
  private readonly controls: OrbitControls;
  private readonly brdf: BrdfMaterial;
  private readonly background: Background;
  private readonly shadowMap = new ShadowMap(1024);
  private readonly object: THREE.Mesh;
  private readonly backFaces: THREE.Mesh;
  private readonly marker: THREE.Mesh;
  private readonly resizeObserver: ResizeObserver;
  private readonly radius: number;
  private readonly pointIntensity: THREE.Vector3;
  private readonly flashIntensity: THREE.Vector3;
  private readonly lightPos = new THREE.Vector3();
  private state: Omit<ViewerState, 'lightPosition' | 'lightIntensity' | 'cameraPosition' | 'target'> = {
    lightMode: 'point',
    environment: kEnvironments[0].name,
    environmentRotationDeg: 0,
    view: 'full',
    exposureEv: 0,
    shadows: true,
    dragMovesLight: false,
  };
  private frameRequest = 0;
  private frames = 0;
  private interacting = false;
  private restFrameMs = 0; // last timed full-resolution frame
  private lastTimedAt = -Infinity;
  private home = new THREE.Vector3(); // the initial camera position
  private readonly basePixelRatio: number;
  private shadowDirty = true;
  private readonly removeListeners: () => void;
  private readonly disposers: (() => void)[] = [];
  private readonly listeners: ((state: ViewerState) => void)[] = [];

  constructor(private readonly container: HTMLElement, model: NativeModel) {
    this.model = model;
    this.radius = model.radius;
    // No MSAA: it doubled the frame time on SwiftShader; HiDPI screens get pixel ratio 2.
    this.renderer = new THREE.WebGLRenderer({ antialias: false });
    this.renderer.outputColorSpace = THREE.LinearSRGBColorSpace; // the shaders encode sRGB
    this.basePixelRatio = Math.min(window.devicePixelRatio || 1, 2);
    this.renderer.setPixelRatio(this.basePixelRatio);
    this.canvas = this.renderer.domElement;
    this.canvas.style.display = 'block';
    this.canvas.style.touchAction = 'none';
    container.appendChild(this.canvas);

    this.brdf = new BrdfMaterial(model.materials, this.shadowMap.uniforms, kEnvironments[0]);
    this.background = new Background(this.brdf.envUniforms, this.brdf.material.uniforms.uExposure, kEnvironments[0]);
    this.scene.add(this.background.mesh);
    this.object = new THREE.Mesh(objectGeometry(model), this.brdf.material);
    this.object.layers.enable(kShadowLayer);
    const upright = uprightRotation(model);
    const center = new THREE.Vector3(...model.center).applyMatrix4(upright);
    this.object.matrixAutoUpdate = false;
    this.object.matrix.copy(upright).setPosition(center.negate());
    this.scene.add(this.object);
    // Back faces in a second, flat pass after the front ones, so that depth rejects the hidden
    // ones before any shading (the BRDF shader then runs once per visible pixel).
    const backMaterial = new THREE.MeshBasicMaterial({ color: kBackFaceColor, side: THREE.BackSide });
    this.backFaces = new THREE.Mesh(this.object.geometry, backMaterial);
    this.backFaces.matrixAutoUpdate = false;
    this.backFaces.matrix.copy(this.object.matrix);
    this.backFaces.renderOrder = 1;
    this.scene.add(this.backFaces);
    this.marker = new THREE.Mesh(
      new THREE.SphereGeometry(0.04 * this.radius, 16, 8),
      new THREE.MeshBasicMaterial({ color: new THREE.Color(1, 0.85, 0.4) }),
    );
    this.scene.add(this.marker);

    this.camera = new THREE.PerspectiveCamera(kFovDeg, 1, this.radius * 0.02, this.radius * 200);
    const defaultDistance = this.placeCamera(upright);
    this.controls = new OrbitControls(this.camera, this.canvas);
    this.controls.minDistance = this.radius * 1.05;
    this.controls.maxDistance = this.radius * 30;
    this.controls.addEventListener('change', () => this.cameraMoved());
    this.controls.addEventListener('start', () => this.setInteracting(true));
    this.controls.addEventListener('end', () => this.setInteracting(false));

    const lightDistance = kLightDistanceRadii * this.radius;
    this.pointIntensity = new THREE.Vector3(1, 1, 1).multiplyScalar(kWhiteRadiance * Math.PI * lightDistance ** 2);
    const kappa = model.flash?.intensity ?? [1, 1, 1];
    const kappaMean = (kappa[0] + kappa[1] + kappa[2]) / 3;
    const flashScale = (kWhiteRadiance * Math.PI * defaultDistance ** 2) / kappaMean;
    this.flashIntensity = new THREE.Vector3(...kappa).multiplyScalar(flashScale);
    this.setLightDirection(-40, 35);

    this.removeListeners = this.listenForDrags();
    this.resizeObserver = new ResizeObserver(() => this.resize());
    this.resizeObserver.observe(container);
    this.resize();
  }

  // Frames the bounding sphere from the first photo's side, 10% margin in the narrower field
  // of view of the container; returns the distance.
  private placeCamera(upright: THREE.Matrix4): number {
    const dir = new THREE.Vector3(0, Math.sin(0.35), Math.cos(0.35));
    if (this.model.cameras.length) {
      const c = new THREE.Vector3(...this.model.cameras[0].centerInWorld).sub(new THREE.Vector3(...this.model.center));
      const rotation = new THREE.Matrix4().extractRotation(upright);
      if (c.lengthSq() > 0) dir.copy(c.applyMatrix4(rotation).normalize());
    }
    const { clientWidth: w, clientHeight: h } = this.container;
    const aspect = w && h ? w / h : 4 / 3;
    const halfV = ((kFovDeg / 2) * Math.PI) / 180;
    const halfFov = Math.min(halfV, Math.atan(Math.tan(halfV) * aspect));
    const distance = (1.1 * this.radius) / Math.sin(halfFov);
    this.camera.position.copy(dir.multiplyScalar(distance));
    this.camera.lookAt(0, 0, 0);
    this.home = this.camera.position.clone();
    return distance;
  }

  // --- public API ---------------------------------------------------------------------------

  // Back to the initial viewpoint (the first photo's side, the whole object in view).
  resetView() {
    this.controls.target.set(0, 0, 0);
    this.camera.position.copy(this.home);
    this.controls.update(); // fires 'change', which renders
  }

  setLightMode(mode: LightMode) {
    if (mode !== 'point' && mode !== 'flash' && mode !== 'environment') {
      throw new Error(`unknown light mode "${mode}"; one of point, flash, environment`);
    }
    this.state.lightMode = mode;
    this.shadowDirty = true;
    this.requestRender();
    this.changed();
  }

  setEnvironment(name: string) {
    findEnvironment(name); // throws on an unknown name
    this.state.environment = name;
    this.applyEnvironment();
  }

  setEnvironmentRotation(degrees: number) {
    this.state.environmentRotationDeg = ((degrees % 360) + 360) % 360;
    this.applyEnvironment();
  }

  setView(view: ViewName) {
    viewCode(view, this.model.materials.bases.length); // throws on an unknown view
    this.state.view = view;
    this.brdf.setView(view);
    this.requestRender();
    this.changed();
  }

  // Every view this model has: the fixed ones, then basis0..basis{B-1}.
  views(): ViewName[] {
    return [...kViewNames, ...this.model.materials.bases.map((_, b) => `basis${b}` as ViewName)];
  }

  // Exposure in stops over the default (EV 0: see kWhiteRadiance).
  setExposure(ev: number) {
    if (!Number.isFinite(ev)) throw new Error(`exposure must be a finite number of stops, got ${ev}`);
    this.state.exposureEv = ev;
    this.brdf.setExposure(ev);
    this.requestRender();
    this.changed();
  }

  setShadows(on: boolean) {
    this.state.shadows = on;
    this.shadowDirty = true;
    this.requestRender();
    this.changed();
  }

  // When on, a plain drag moves the light (shift-drag always does); otherwise it orbits.
  setDragMovesLight(on: boolean) {
    this.state.dragMovesLight = on;
    this.changed();
  }

  // The point light's position in the world frame (model units, the object's centre at 0).
  setLightPosition(position: Vec3) {
    if (!position.every(Number.isFinite)) throw new Error('light position must be finite');
    this.lightPos.set(...position);
    this.marker.position.copy(this.lightPos);
    this.shadowDirty = true;
    this.requestRender();
  }

  // The point light on its current sphere (3 bounding radii at first): azimuth about +y from
  // +z toward +x, elevation above the horizontal plane.
  setLightDirection(azimuthDeg: number, elevationDeg: number) {
    const r = this.lightPos.length() || kLightDistanceRadii * this.radius;
    const e = (Math.max(-89, Math.min(89, elevationDeg)) * Math.PI) / 180;
    const a = (azimuthDeg * Math.PI) / 180;
    this.setLightPosition([r * Math.cos(e) * Math.sin(a), r * Math.sin(e), r * Math.cos(e) * Math.cos(a)]);
  }

  getState(): ViewerState {
    const flash = this.lightMode() === 'flash';
    const p = flash ? this.flashPosition() : this.lightPos;
    return {
      ...this.state,
      lightPosition: p.toArray() as Vec3,
      lightIntensity: (flash ? this.flashIntensity : this.pointIntensity).toArray() as Vec3,
      cameraPosition: this.camera.position.toArray() as Vec3,
      target: this.controls.target.toArray() as Vec3,
    };
  }

  // Renders `frames` frames back to back at full resolution, each waited for (a one-pixel read
  // forces the GPU to finish) and each with its shadow pass (what a moving light costs), after
  // one warm-up frame.
  async measureFrameTime(frames: number): Promise<FrameTiming> {
    const gl = this.renderer.getContext();
    const probe = new Uint8Array(4);
    this.renderNow();
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, probe);
    const times: number[] = [];
    for (let i = 0; i < Math.max(1, frames); ++i) {
      const t0 = performance.now();
      this.shadowDirty = true; // count the shadow pass, as a moving light costs it
      this.renderNow();
      gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, probe);
      times.push(performance.now() - t0);
      await new Promise((resolve) => setTimeout(resolve, 0)); // let the page breathe
    }
    times.sort((a, b) => a - b);
    const mid = times.length >> 1;
    const medianMs = times.length % 2 ? times[mid] : (times[mid - 1] + times[mid]) / 2;
    return { medianMs, renderer: this.rendererName() };
  }

  // Frames rendered so far (on demand: it stays put while nothing changes).
  get framesRendered(): number {
    return this.frames;
  }

  // Where mesh vertex `index` lands in the drawing buffer (pixels, top-left origin), the
  // cosine between its shading normal and the direction to the camera, and its position and
  // normal in the world frame; null when it is behind the camera or off the canvas. Occlusion
  // is not considered.
  projectVertex(index: number): ProjectedVertex | null {
    const { positions, normals, numVertices } = this.model.mesh;
    if (!(index >= 0 && index < numVertices)) throw new Error(`vertex ${index} out of range [0, ${numVertices})`);
    this.camera.updateMatrixWorld();
    const world = new THREE.Vector3().fromArray(positions, 3 * index).applyMatrix4(this.object.matrix);
    const p = world.clone();
    const n = new THREE.Vector3().fromArray(normals, 3 * index).transformDirection(this.object.matrix);
    const facing = n.dot(this.camera.position.clone().sub(p).normalize());
    const ndc = p.project(this.camera);
    if (ndc.z < -1 || ndc.z > 1 || Math.abs(ndc.x) > 1 || Math.abs(ndc.y) > 1) return null;
    const gl = this.renderer.getContext();
    return {
      x: ((ndc.x + 1) / 2) * gl.drawingBufferWidth,
      y: ((1 - ndc.y) / 2) * gl.drawingBufferHeight,
      facing,
      positionInWorld: world.toArray() as Vec3,
      normalInWorld: n.toArray() as Vec3,
    };
  }

  // Renders now and reads the drawing buffer back (for tests and screenshots).
  capturePixels(): Pixels {
    this.renderNow();
    const gl = this.renderer.getContext();
    const width = gl.drawingBufferWidth;
    const height = gl.drawingBufferHeight;
    const flipped = new Uint8Array(4 * width * height);
    gl.readPixels(0, 0, width, height, gl.RGBA, gl.UNSIGNED_BYTE, flipped);
    const pixels = new Uint8Array(flipped.length);
    const row = 4 * width;
    for (let y = 0; y < height; ++y) {
      pixels.set(flipped.subarray((height - 1 - y) * row, (height - y) * row), y * row);
    }
    return { width, height, pixels };
  }

  // `listener` hears every change a setter makes (light mode, environment and its rotation,
  // view, exposure, shadows, drag mode), from the API and from drags alike.
  onChange(listener: (state: ViewerState) => void) {
    this.listeners.push(listener);
  }

  private changed() {
    if (this.listeners.length === 0) return;
    const state = this.getState();
    this.listeners.forEach((listener) => listener(state));
  }

  // `callback` runs at dispose(), after the viewer's own resources are released.
  onDispose(callback: () => void) {
    this.disposers.push(callback);
  }

  dispose() {
    cancelAnimationFrame(this.frameRequest);
    this.frameRequest = 0;
    this.resizeObserver.disconnect();
    this.removeListeners();
    this.controls.dispose();
    this.object.geometry.dispose();
    this.brdf.dispose();
    this.background.dispose();
    this.shadowMap.dispose();
    this.marker.geometry.dispose();
    (this.marker.material as THREE.Material).dispose();
    (this.backFaces.material as THREE.Material).dispose();
    this.renderer.dispose();
    this.canvas.remove();
    this.disposers.splice(0).forEach((callback) => callback());
  }

  // --- rendering ----------------------------------------------------------------------------

  requestRender() {
    if (this.frameRequest) return;
    this.frameRequest = requestAnimationFrame(() => {
      this.frameRequest = 0;
      this.renderAtRest();
    });
  }

  private lightMode(): LightMode {
    return this.state.lightMode;
  }

  private applyEnvironment() {
    const env = findEnvironment(this.state.environment);
    this.brdf.setEnvironment(env, this.state.environmentRotationDeg);
    this.background.setEnvironment(env);
    this.requestRender();
    this.changed();
  }

  private cameraMoved() {
    if (this.lightMode() === 'flash') this.shadowDirty = true;
    this.requestRender();
  }

  // The flash in the world: position_in_cam_m is in COLMAP's camera frame (+y down, +z
  // forward); three's camera looks down -z with +y up.
  private flashPosition(): THREE.Vector3 {
    const p = this.model.flash?.positionInCam ?? [0, 0, 0];
    this.camera.updateMatrixWorld();
    return new THREE.Vector3(p[0], -p[1], -p[2]).applyMatrix4(this.camera.matrixWorld);
  }

  private updateLighting() {
    const mode = this.lightMode();
    this.marker.visible = mode === 'point';
    this.background.showEnvironment(mode === 'environment');
    if (mode === 'environment') {
      this.brdf.useEnvironment();
      this.shadowMap.disable();
      return;
    }
    const flash = mode === 'flash';
    const position = flash ? this.flashPosition() : this.lightPos;
    const axis = flash ? this.camera.getWorldDirection(new THREE.Vector3()) : null;
    const falloff = flash ? (this.model.flash?.falloffExponent ?? 0) : 0;
    this.brdf.setPointLight(position, flash ? this.flashIntensity : this.pointIntensity, axis, falloff);
    if (!this.state.shadows) {
      this.shadowMap.disable();
    } else if (this.shadowDirty) {
      this.shadowMap.update(this.renderer, this.scene, position, new THREE.Vector3(), this.radius);
    }
    this.shadowDirty = false;
  }

  private renderNow() {
    const scale = this.interacting && this.restFrameMs > kSlowFrameMs ? 0.5 : 1;
    const ratio = this.basePixelRatio * scale;
    if (this.renderer.getPixelRatio() !== ratio) this.renderer.setPixelRatio(ratio);
    this.camera.updateMatrixWorld();
    this.updateLighting();
    this.background.update(this.camera);
    this.renderer.render(this.scene, this.camera);
    ++this.frames;
  }

  // A frame requested at rest, timed now and then (the one-pixel read waits for the GPU) to
  // decide whether drags need the half-resolution frames.
  private renderAtRest() {
    const t0 = performance.now();
    this.renderNow();
    if (this.interacting || t0 - this.lastTimedAt < 2000) return;
    const gl = this.renderer.getContext();
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, new Uint8Array(4));
    this.restFrameMs = performance.now() - t0;
    this.lastTimedAt = t0;
  }

  private setInteracting(on: boolean) {
    this.interacting = on;
    if (!on) this.requestRender(); // back to full resolution
  }

  private resize() {
    const width = this.container.clientWidth;
    const height = this.container.clientHeight;
    if (width === 0 || height === 0) return; // hidden: keep the last size
    this.renderer.setSize(width, height);
    this.camera.aspect = width / height;
    this.camera.updateProjectionMatrix();
    this.requestRender();
  }

  private rendererName(): string {
    const gl = this.renderer.getContext();
    const info = gl.getExtension('WEBGL_debug_renderer_info');
    return String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
  }

  // --- light dragging -----------------------------------------------------------------------

  // Shift-drag (or any drag with setDragMovesLight) moves the point light on its sphere, or
  // turns the environment about +y in environment mode; the flash stays at the camera.
  private listenForDrags(): () => void {
    return listenForLightDrags(this.canvas, {
      begins: (e) => (e.shiftKey || this.state.dragMovesLight) && this.lightMode() !== 'flash' && e.button === 0,
      start: () => {
        this.controls.enabled = false;
        this.setInteracting(true);
      },
      move: (dx, dy) => this.dragLight(dx, dy),
      end: () => {
        this.controls.enabled = true;
        this.setInteracting(false);
      },
    });
  }

  // Turntable: right turns the light about +y (to the right while it is on the camera's side),
  // up raises it.
  private dragLight(dxDeg: number, dyDeg: number) {
    if (this.lightMode() === 'environment') {
      this.setEnvironmentRotation(this.state.environmentRotationDeg + dxDeg);
      return;
    }
    const p = this.lightPos;
    const azimuth = (Math.atan2(p.x, p.z) * 180) / Math.PI;
    const elevation = (Math.asin(Math.max(-1, Math.min(1, p.y / p.length()))) * 180) / Math.PI;
    this.setLightDirection(azimuth + dxDeg, elevation - dyDeg);
  }
}
