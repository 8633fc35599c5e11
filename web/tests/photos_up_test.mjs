// Unit test of src/viewer/photos_up.ts (bundled for node by esbuild): walk-arounds with a known
// up, upright, with every other portrait stored sideways, and all but one sideways, must give
// that up within 5 degrees (the shots' roll, 5 degrees rms, limits it; the C++ twin,
// common/camera/up_axis.h, is held to the same in coverage_test and export_test).
// usage: node tests/photos_up_test.mjs
import { build } from 'esbuild';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const dir = mkdtempSync(join(tmpdir(), 'photos-up-'));
const fail = (message) => {
  console.log(`FAIL: ${message}`);
  process.exitCode = 1;
};
try {
  await build({ entryPoints: [resolve(here, '../src/viewer/photos_up.ts')], bundle: true,
    format: 'esm', platform: 'node', outfile: join(dir, 'photos_up.mjs'), logLevel: 'warning' });
  const { photosUp, symmetricEigen } = await import(pathToFileURL(join(dir, 'photos_up.mjs')).href);

  const eig = symmetricEigen([4, 1, 0, 1, 3, 0, 0, 0, 1]);
  if (Math.abs(eig.values[0] - 1) > 1e-9 || Math.abs(eig.values[2] - (3.5 + Math.sqrt(1.25))) > 1e-9) {
    fail(`eigenvalues ${eig.values}`);
  }
  let seed = 7;
  const random = () => ((seed = (seed * 1103515245 + 12345) % 2147483648) / 2147483648);
  const gauss = () => Math.sqrt(-2 * Math.log(random() + 1e-12)) * Math.cos(2 * Math.PI * random());
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const unit = (a) => { const n = Math.hypot(...a); return a.map((v) => v / n); };
  const rotate = (v, axis, angle) => {  // Rodrigues
    const c = Math.cos(angle), s = Math.sin(angle), k = unit(axis), d = k[0] * v[0] + k[1] * v[1] + k[2] * v[2];
    const kv = cross(k, v);
    return v.map((x, i) => x * c + kv[i] * s + k[i] * d * (1 - c));
  };
  // A camera at `eye` looking at the origin with world up `up`, rolled by `roll` (radians).
  const camera = (eye, up, roll) => {
    const forward = unit(sub([0, 0, 0], eye));
    const right = rotate(unit(cross(forward, up)), forward, roll);
    const down = rotate(unit(cross(forward, unit(cross(forward, up)))), forward, roll);
    return { centerInWorld: eye, rightInWorld: right, upInWorld: down.map((v) => -v), forwardInWorld: forward };
  };
  const trueUp = unit([0.3, -0.9, 0.3]);  // about COLMAP's -y
  const basis1 = unit(cross(trueUp, [1, 0, 0])), basis2 = cross(basis1, trueUp);
  for (const sideways of ['none', 'every other', 'all but the first']) {
    const cams = [];
    for (let k = 0; k < 20; ++k) {  // 240 degrees of a walk, 5-40 degrees up
      const az = (k / 30) * 2 * Math.PI, el = ((5 + 35 * (0.5 + 0.5 * Math.sin(az))) * Math.PI) / 180;
      const eye = [0, 1, 2].map((i) => 3 * (Math.cos(el) * (Math.cos(az) * basis1[i] + Math.sin(az) * basis2[i]) + Math.sin(el) * trueUp[i]));
      const turned = sideways === 'every other' ? k % 2 === 1 : sideways === 'all but the first' ? k > 0 : false;
      cams.push(camera(eye, trueUp, (5 * Math.PI / 180) * gauss() + (turned ? Math.PI / 2 : 0)));
    }
    const up = photosUp(cams, [0, 0, 0]);
    const degrees = (Math.acos(Math.min(1, up[0] * trueUp[0] + up[1] * trueUp[1] + up[2] * trueUp[2])) * 180) / Math.PI;
    if (!(degrees < 5)) fail(`${sideways} sideways: up is ${degrees.toFixed(1)} degrees off`);
    else console.log(`ok   ${sideways} sideways: up within ${degrees.toFixed(1)} degrees`);
  }
  if (photosUp([], [0, 0, 0]).join() !== '0,0,1') fail('no cameras must give +z');
  if (!process.exitCode) console.log('PASS photos_up_test');
} finally {
  rmSync(dir, { recursive: true, force: true });
}
