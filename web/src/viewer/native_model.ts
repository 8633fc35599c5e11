// Readers for the native model (docs/FORMATS.md, "Native model"): mesh.ply, materials.json,
// sparse/images.txt and flash.json, validated as common/formats/native_model.cc and
// common/brdf/brdf.cc validate them, so that the viewer refuses what the pipeline would refuse.
// Every Error names the file and the field or line that is wrong.

import { photosUp } from './photos_up';
import { flipWinding, parsePly, windingAgreement, type MeshData } from './ply';

export type { MeshData } from './ply';
export type Vec3 = [number, number, number];

export const kMaterialsFormat = 'svbrdf.basis.v1';
// Two vec4 vertex attributes carry the weights to the shader.
export const kMaxBases = 8;

// The parameters every basis shares ("model" in materials.json; brdf.h LobeModel).
export interface LobeModel {
  numBins: number; // N >= 2 table entries
  thetaMaxRad: number; // theta_h of the last bin, in (0, pi/2]; T = 0 beyond it
  fresnel: 'none' | 'schlick';
  f0: number; // Schlick normal-incidence reflectance, in (0, 1]
  shadowing: 'none' | 'v-cavity';
}

export interface Basis {
  name: string;
  diffuse: Vec3; // rho_d, linear RGB albedo in [0, 1]
  specular: Float32Array; // N RGB triples T(theta_h_k), 1/sr, non-increasing in k
}

export interface Materials {
  model: LobeModel;
  bases: Basis[];
}

// One photo's camera, from images.txt (COLMAP: cam_from_world = (R, t), camera +y down).
export interface CameraPose {
  imageId: number;
  name: string;
  centerInWorld: Vec3; // -R^T t, model units
  upInWorld: Vec3; // R^T (0, -1, 0): the photo's "up"
  rightInWorld: Vec3; // R^T (1, 0, 0): the photo's "right"
  forwardInWorld: Vec3; // R^T (0, 0, 1): the optical axis
}

export interface Flash {
  positionInCam: Vec3; // offset from the lens in the COLMAP camera frame, model units
  intensity: Vec3; // kappa, linear RGB
  falloffExponent: number; // beam cos^p about the camera's +z axis; 0 = isotropic
  ambient: Vec3; // room light of the photos; relighting leaves it out
}

export interface NativeModel {
  mesh: MeshData;
  materials: Materials;
  cameras: CameraPose[]; // empty without images.txt
  flash: Flash | null;
  center: Vec3; // bounding sphere of the vertices, model frame and units
  radius: number;
  // Unit "up" of the object in the model frame from the photos (photos_up.ts, the export's rule),
  // or +z (the simulator's up axis) when there are no cameras.
  upInModel: Vec3;
}

export interface NativeModelFiles {
  mesh: ArrayBuffer;
  materials: string;
  flash?: string;
  images?: string;
}

// Reads and cross-checks the parts; throws an Error naming the file and what is wrong.
export function loadNativeModel(files: NativeModelFiles): NativeModel {
  const mesh = parsePly(files.mesh, 'mesh.ply');
  // The shader culls by winding; make front faces the side the shading normals point to.
  if (windingAgreement(mesh) < 0.5) flipWinding(mesh);
  const materials = parseMaterials(files.materials, 'materials.json');
  const nb = materials.bases.length;
  if (nb > 1 && mesh.numWeights !== nb) {
    throw new Error(
      `mesh.ply has ${mesh.numWeights} weight properties (w0..) but materials.json has ` +
        `${nb} bases; the two must come from the same result`,
    );
  }
  const cameras = files.images ? parseImagesTxt(files.images, 'sparse/images.txt') : [];
  const flash = files.flash ? parseFlash(files.flash, 'flash.json') : null;
  const { center, radius } = boundingSphere(mesh.positions);
  return { mesh, materials, cameras, flash, center, radius, upInModel: photosUp(cameras, center) };
}

// ---------------------------------------------------------------------------------------------
// materials.json

function parseJson(text: string, file: string): Record<string, unknown> {
  let j: unknown;
  try {
    j = JSON.parse(text);
  } catch (e) {
    throw new Error(`${file}: not valid JSON (${(e as Error).message}); check the file`);
  }
  if (typeof j !== 'object' || j === null || Array.isArray(j)) {
    throw new Error(`${file}: top level must be an object`);
  }
  return j as Record<string, unknown>;
}

function readNumber(
  obj: Record<string, unknown>,
  key: string,
  field: string,
  fallback?: number,
): number {
  const v = obj[key];
  if (v === undefined) {
    if (fallback !== undefined) return fallback;
    throw new Error(`${field}.${key} is missing`);
  }
  if (typeof v !== 'number' || !Number.isFinite(v)) {
    throw new Error(`${field}.${key} must be a number`);
  }
  return v;
}

function readRgb(v: unknown, field: string): Vec3 {
  if (!Array.isArray(v) || v.length !== 3 || !v.every((x) => typeof x === 'number')) {
    throw new Error(`${field} must be an array of 3 numbers`);
  }
  const rgb = v as number[];
  if (!rgb.every(Number.isFinite)) throw new Error(`${field} must be finite`);
  return [rgb[0], rgb[1], rgb[2]];
}

function parseLobeModel(jm: Record<string, unknown>): LobeModel {
  const bins = readNumber(jm, 'num_bins', 'model');
  if (!Number.isInteger(bins) || bins < 2) {
    throw new Error(`model.num_bins must be an integer >= 2, got ${bins}`);
  }
  const thetaMaxDeg = readNumber(jm, 'theta_max_deg', 'model', 90);
  if (!(thetaMaxDeg > 0 && thetaMaxDeg <= 90 + 1e-7)) {
    throw new Error(`model.theta_max must be in (0, 90] degrees, got ${thetaMaxDeg}`);
  }
  const model: LobeModel = {
    numBins: bins,
    thetaMaxRad: (thetaMaxDeg * Math.PI) / 180,
    fresnel: 'schlick',
    f0: 0.04,
    shadowing: 'v-cavity',
  };
  if (jm.fresnel !== undefined) {
    const f = jm.fresnel as Record<string, unknown>;
    const type = typeof f === 'object' && f !== null ? f.type : undefined;
    if (type === 'none') {
      model.fresnel = 'none';
    } else if (type === 'schlick') {
      model.f0 = readNumber(f, 'f0', 'model.fresnel', 0.04);
      if (!(model.f0 > 0 && model.f0 <= 1)) {
        throw new Error(`model.fresnel.f0 must be in (0, 1], got ${model.f0}`);
      }
    } else {
      throw new Error('model.fresnel.type must be "schlick" or "none"');
    }
  }
  if (jm.shadowing !== undefined) {
    if (jm.shadowing !== 'v-cavity' && jm.shadowing !== 'none') {
      throw new Error('model.shadowing must be "v-cavity" or "none"');
    }
    model.shadowing = jm.shadowing;
  }
  return model;
}

// As brdf.cc BasisBrdf::Validate: albedo in [0, 1], N finite non-negative non-increasing entries.
function parseBasis(jb: unknown, b: number, numBins: number): Basis {
  const field = `bases[${b}]`;
  if (typeof jb !== 'object' || jb === null) throw new Error(`${field} must be an object`);
  const o = jb as Record<string, unknown>;
  if (o.diffuse === undefined || o.specular === undefined) {
    throw new Error(`${field} needs "diffuse" and "specular"`);
  }
  const diffuse = readRgb(o.diffuse, `${field}.diffuse`);
  diffuse.forEach((v, c) => {
    if (v < 0 || v > 1) throw new Error(`${field}.diffuse[${c}] must be in [0, 1], got ${v}`);
  });
  if (!Array.isArray(o.specular)) throw new Error(`${field}.specular must be an array`);
  if (o.specular.length !== numBins) {
    throw new Error(
      `${field}.specular has ${o.specular.length} entries but model.num_bins is ${numBins}`,
    );
  }
  const specular = new Float32Array(3 * numBins);
  const table = o.specular as unknown[];
  for (let k = 0; k < numBins; ++k) {
    const v = readRgb(table[k], `${field}.specular[${k}]`);
    for (let c = 0; c < 3; ++c) {
      if (v[c] < 0) throw new Error(`${field}.specular[${k}] must be >= 0, got ${v[c]}`);
      const prev = k > 0 ? (table[k - 1] as number[])[c] : Infinity;
      // Relative slack as brdf.cc: tables written as text lose the last digits.
      if (v[c] > prev * (1 + 1e-6) + 1e-12) {
        throw new Error(
          `${field}.specular[${k}] increases over specular[${k - 1}] (${v[c]} > ${prev}); ` +
            'the lobe must be non-increasing in theta_h',
        );
      }
      specular[3 * k + c] = v[c];
    }
  }
  const name = typeof o.name === 'string' && o.name.length > 0 ? o.name : `basis${b}`;
  return { name, diffuse, specular };
}

export function parseMaterials(text: string, file = 'materials.json'): Materials {
  const j = parseJson(text, file);
  try {
    if (j.format !== kMaterialsFormat) {
      throw new Error(`format must be "${kMaterialsFormat}", got ${JSON.stringify(j.format)}`);
    }
    if (typeof j.model !== 'object' || j.model === null) {
      throw new Error('model is missing or not an object');
    }
    const model = parseLobeModel(j.model as Record<string, unknown>);
    if (!Array.isArray(j.bases)) throw new Error('bases is missing or not an array');
    if (j.bases.length === 0) throw new Error('bases is empty: a model needs >= 1 basis');
    if (j.bases.length > kMaxBases) {
      throw new Error(`bases has ${j.bases.length} entries; the viewer shows at most ${kMaxBases}`);
    }
    const bases = j.bases.map((jb, b) => parseBasis(jb, b, model.numBins));
    return { model, bases };
  } catch (e) {
    throw new Error(`${file}: ${(e as Error).message}`);
  }
}

// ---------------------------------------------------------------------------------------------
// sparse/images.txt

// Rotation matrix (row-major) of a unit quaternion (w, x, y, z), as Eigen and COLMAP use it.
function quaternionToMatrix(w: number, x: number, y: number, z: number): number[] {
  const n = Math.hypot(w, x, y, z);
  [w, x, y, z] = [w / n, x / n, y / n, z / n];
  return [
    1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
    2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
    2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
  ];
}

// COLMAP writes two lines per image (the pose, then its 2D points, possibly empty); comment
// lines start with '#'.
export function parseImagesTxt(text: string, file = 'sparse/images.txt'): CameraPose[] {
  const lines = text.split(/\r?\n/);
  const poses: CameraPose[] = [];
  let expectPose = true;
  lines.forEach((raw, index) => {
    const line = raw.trim();
    if (line.startsWith('#')) return;
    if (!expectPose) {
      expectPose = true; // the POINTS2D line
      return;
    }
    if (line === '') return;
    const words = line.split(/\s+/);
    const nums = words.slice(0, 9).map(Number);
    if (words.length < 10 || !nums.every(Number.isFinite)) {
      throw new Error(
        `${file} line ${index + 1}: expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME`,
      );
    }
    const [id, qw, qx, qy, qz, tx, ty, tz] = nums;
    if (Math.hypot(qw, qx, qy, qz) < 1e-9) {
      throw new Error(`${file} line ${index + 1}: the quaternion is zero`);
    }
    const r = quaternionToMatrix(qw, qx, qy, qz);
    // R^T v picks rows of R: centre = -R^T t, right = row 0, up = -row 1, forward = row 2.
    const center: Vec3 = [
      -(r[0] * tx + r[3] * ty + r[6] * tz),
      -(r[1] * tx + r[4] * ty + r[7] * tz),
      -(r[2] * tx + r[5] * ty + r[8] * tz),
    ];
    poses.push({
      imageId: id,
      name: words.slice(9).join(' '),
      centerInWorld: center,
      upInWorld: [-r[3], -r[4], -r[5]],
      rightInWorld: [r[0], r[1], r[2]],
      forwardInWorld: [r[6], r[7], r[8]],
    });
    expectPose = false;
  });
  return poses.sort((a, b) => a.imageId - b.imageId);
}

// ---------------------------------------------------------------------------------------------
// flash.json

export function parseFlash(text: string, file = 'flash.json'): Flash {
  const j = parseJson(text, file);
  try {
    const flash: Flash = {
      positionInCam: j.position_in_cam_m ? readRgb(j.position_in_cam_m, 'position_in_cam_m') : [0, 0, 0],
      intensity: j.intensity ? readRgb(j.intensity, 'intensity') : [1, 1, 1],
      falloffExponent: readNumber(j, 'falloff_exponent', 'flash', 0),
      ambient: j.ambient ? readRgb(j.ambient, 'ambient') : [0, 0, 0],
    };
    if (flash.falloffExponent < 0) throw new Error('falloff_exponent must be >= 0');
    if (flash.ambient.some((v) => v < 0)) throw new Error('ambient must be >= 0');
    if (flash.intensity.some((v) => v < 0) || flash.intensity.every((v) => v === 0)) {
      throw new Error('intensity must be >= 0 and not all zero');
    }
    return flash;
  } catch (e) {
    throw new Error(`${file}: ${(e as Error).message}`);
  }
}

// ---------------------------------------------------------------------------------------------
// Derived figures

// Centre of the bounding box and the largest distance from it: within a few percent of the
// minimal sphere for compact objects, and one pass.
export function boundingSphere(positions: Float32Array): { center: Vec3; radius: number } {
  const lo = [Infinity, Infinity, Infinity];
  const hi = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < positions.length; i += 3) {
    for (let c = 0; c < 3; ++c) {
      lo[c] = Math.min(lo[c], positions[i + c]);
      hi[c] = Math.max(hi[c], positions[i + c]);
    }
  }
  const center: Vec3 = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
  let r2 = 0;
  for (let i = 0; i < positions.length; i += 3) {
    const dx = positions[i] - center[0];
    const dy = positions[i + 1] - center[1];
    const dz = positions[i + 2] - center[2];
    r2 = Math.max(r2, dx * dx + dy * dy + dz * dz);
  }
  return { center, radius: Math.sqrt(r2) || 1 };
}
