// The object's up from its photos: common/camera/up_axis.h's rule, so that the viewer and the
// exported glb stand the same way. One image axis of each hand-held photo is horizontal (x when
// stored upright, y for a portrait stored sideways); up is the direction most nearly
// perpendicular to one axis of every photo (the best of kCandidates directions of a
// hemisphere, refined as the least eigenvector of the picked axes' scatter), signed by the
// upright photos' own up, or by the cameras being above the object when every photo is
// sideways. Narrow arcs fix no up: there the photos' mean up is taken.
import type { CameraPose, Vec3 } from './native_model';

const kCandidates = 2000;

const dot = (a: Vec3, b: Vec3) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const normalised = (a: Vec3): Vec3 => {
  const n = Math.hypot(a[0], a[1], a[2]) || 1;
  return [a[0] / n, a[1] / n, a[2] / n];
};

// Eigenvalues (ascending) and unit eigenvectors of a symmetric 3x3 matrix (row-major), by
// cyclic Jacobi rotations.
export function symmetricEigen(m: number[]): { values: number[]; vectors: Vec3[] } {
  const a = [[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]];
  const v = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
  for (let sweep = 0; sweep < 50; ++sweep) {
    const off = a[0][1] ** 2 + a[0][2] ** 2 + a[1][2] ** 2;
    if (off < 1e-30) break;
    for (const [p, q] of [[0, 1], [0, 2], [1, 2]]) {
      if (Math.abs(a[p][q]) < 1e-300) continue;
      const theta = (a[q][q] - a[p][p]) / (2 * a[p][q]);
      const t = Math.sign(theta || 1) / (Math.abs(theta) + Math.sqrt(theta * theta + 1));
      const c = 1 / Math.sqrt(t * t + 1), s = t * c;
      for (let k = 0; k < 3; ++k) {  // a = J^T a J
        const akp = a[k][p], akq = a[k][q];
        a[k][p] = c * akp - s * akq;
        a[k][q] = s * akp + c * akq;
      }
      for (let k = 0; k < 3; ++k) {
        const apk = a[p][k], aqk = a[q][k];
        a[p][k] = c * apk - s * aqk;
        a[q][k] = s * apk + c * aqk;
      }
      for (let k = 0; k < 3; ++k) {
        const vkp = v[k][p], vkq = v[k][q];
        v[k][p] = c * vkp - s * vkq;
        v[k][q] = s * vkp + c * vkq;
      }
    }
  }
  const order = [0, 1, 2].sort((i, j) => a[i][i] - a[j][j]);
  return {
    values: order.map((i) => a[i][i]),
    vectors: order.map((i) => normalised([v[0][i], v[1][i], v[2][i]])),
  };
}

// Unit up in the model frame; +z without cameras (the simulator's up).
export function photosUp(cameras: CameraPose[], center: Vec3): Vec3 {
  if (cameras.length === 0) return [0, 0, 1];
  const meanUp: Vec3 = [0, 0, 0], meanCenter: Vec3 = [0, 0, 0];
  for (const cam of cameras) {
    for (let c = 0; c < 3; ++c) {
      meanUp[c] += cam.upInWorld[c];
      meanCenter[c] += cam.centerInWorld[c] / cameras.length;
    }
  }
  // The image's +x and +y in the world: right, and down = -up.
  const xs = cameras.map((cam) => cam.rightInWorld);
  const ys = cameras.map((cam): Vec3 => [-cam.upInWorld[0], -cam.upInWorld[1], -cam.upInWorld[2]]);
  let best: Vec3 = [0, 0, 1], bestCost = Infinity;
  for (let k = 0; k < kCandidates; ++k) {  // a Fibonacci spiral over the upper hemisphere
    const z = (k + 0.5) / kCandidates, phi = k * Math.PI * (3 - Math.sqrt(5)), r = Math.sqrt(1 - z * z);
    const candidate: Vec3 = [r * Math.cos(phi), r * Math.sin(phi), z];
    let cost = 0;
    for (let i = 0; i < xs.length; ++i) {
      cost += Math.min(dot(xs[i], candidate) ** 2, dot(ys[i], candidate) ** 2);
    }
    if (cost < bestCost) [best, bestCost] = [candidate, cost];
  }
  const scatter = new Array(9).fill(0);
  const uprightUp: Vec3 = [0, 0, 0];
  xs.forEach((x, i) => {
    const upright = Math.abs(dot(x, best)) < Math.abs(dot(ys[i], best));
    const h = upright ? x : ys[i];
    for (let r = 0; r < 3; ++r) for (let c = 0; c < 3; ++c) scatter[3 * r + c] += h[r] * h[c];
    if (upright) for (let c = 0; c < 3; ++c) uprightUp[c] -= ys[i][c];
  });
  const { values, vectors } = symmetricEigen(scatter);
  if (values[1] < 0.1 * values[2]) return normalised(meanUp);
  const up = vectors[0];
  const toward: Vec3 = [meanCenter[0] - center[0], meanCenter[1] - center[1], meanCenter[2] - center[2]];
  const sign = dot(uprightUp, uprightUp) > 0 ? dot(up, uprightUp) : dot(up, toward);
  return sign < 0 ? [-up[0], -up[1], -up[2]] : up;
}
