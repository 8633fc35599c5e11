#!/usr/bin/env node
// Browser test of the native-model viewer (src/viewer/): bundles a page that mounts it on a
// result directory, opens it in headless Chromium (WebGL on SwiftShader) and checks the
// pictures against the data.
//
// usage: node tests/viewer_test.mjs RESULT_DIR [--save DIR] [--frame-time]
//   RESULT_DIR holds mesh.ply, materials.json and optionally flash.json, sparse/images.txt.
//   --save DIR writes a screenshot of each view there (for people; the checks do not need it).
//   --frame-time skips the checks and only measures frames (the viewer benchmark of
//   docs/BENCHMARKS.md, on any result, e.g. a `bench` one with ~200k vertices).
// Exit 0 on pass; 1 with "FAIL: reason".
//
// Slow (about 30 s on SwiftShader for a 50k-vertex mesh): it renders some 40 frames.

import { build } from 'esbuild';
import { mkdtempSync, readFileSync, existsSync, mkdirSync, rmSync, writeFileSync } from 'node:fs';
import { createServer } from 'node:http';
import { tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const kWebDir = resolve(dirname(fileURLToPath(import.meta.url)), '..');
const kWidth = 480;
const kHeight = 360;
// The viewer's flat background under the point light (background.ts kFlatBackground * 255).
const kBackground = [33, 34, 37];
const kChromium = '/usr/bin/chromium';
const kChromiumArgs = [
  '--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update',
  '--disable-sync', '--no-first-run', '--use-gl=angle', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
];

class TestFailure extends Error {}
function check(ok, message) {
  if (!ok) throw new TestFailure(message);
}

// ------------------------------------------------------------------------------------------
// The page

const kPageEntry = `
import { mountViewer } from './src/viewer/controls';
import { probeBrdf } from './src/viewer/brdf_probe';
import { evalMixture, makeBrdfAngles } from './src/viewer/brdf';
import { loadNativeModel } from './src/viewer/native_model';

async function fetchModel() {
  const get = async (name) => {
    const r = await fetch('/model/' + name);
    return r.ok ? r : null;
  };
  const mesh = await (await get('mesh.ply')).arrayBuffer();
  const materials = await (await get('materials.json')).text();
  const flash = await get('flash.json');
  const images = await get('sparse/images.txt');
  return {
    mesh,
    materials,
    flash: flash ? await flash.text() : undefined,
    images: images ? await images.text() : undefined,
  };
}

function toBase64(bytes) {
  let s = '';
  for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode(...bytes.subarray(i, i + 0x8000));
  return btoa(s);
}

// Deterministic random numbers (mulberry32).
function rng(seed) {
  return () => {
    seed = (seed + 0x6d2b79f5) | 0;
    let t = Math.imul(seed ^ (seed >>> 15), 1 | seed);
    t = (t + Math.imul(t ^ (t >>> 7), 61 | t)) ^ t;
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

// Random (n, i, o, w): o uniform over n's hemisphere, h within 70 degrees of n (past
// theta_max, to cross the cut-off), i the mirror of o about h; every vector float32.
function brdfCases(count, numBases, random) {
  const unit = () => {
    const z = 2 * random() - 1, phi = 2 * Math.PI * random(), s = Math.sqrt(1 - z * z);
    return [s * Math.cos(phi), s * Math.sin(phi), z];
  };
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const norm = (v) => { const l = Math.hypot(...v); return v.map((x) => Math.fround(x / l)); };
  const cases = [];
  while (cases.length < count) {
    const n = norm(unit());
    let o = unit();
    if (dot(o, n) < 0) o = o.map((x) => -x);
    const th = (70 * Math.PI / 180) * random() ** 2;
    const t = unit();
    const tangent = norm(t.map((x, k) => x - dot(t, n) * n[k]));
    const h = norm(n.map((x, k) => Math.cos(th) * x + Math.sin(th) * tangent[k]));
    const oh = dot(o, h);
    const i = norm(h.map((x, k) => 2 * oh * x - o[k]));
    let w = Array.from({ length: numBases }, () => random() ** 3);
    if (random() < 0.3) w = w.map((_, b) => (b === cases.length % numBases ? 1 : 0));
    const sum = w.reduce((a, b) => a + b, 0) || 1;
    cases.push({ n, i, o: norm(o), weights: w.map((x) => Math.fround(x / sum)) });
  }
  return cases;
}

// Largest difference between the GPU's BRDF and brdf.ts's, relative to max(|f|, 1e-3).
function brdfCheck(materials, count) {
  const cases = brdfCases(count, materials.bases.length, rng(7));
  const gpu = probeBrdf(materials, cases);
  let maxRel = 0, validMismatch = 0, compared = 0, skipped = 0;
  cases.forEach((c, k) => {
    const a = makeBrdfAngles(c.n, c.i, c.o);
    // Configurations within float rounding of a threshold may go either way.
    const nearEdge = [c.n[0]*c.i[0]+c.n[1]*c.i[1]+c.n[2]*c.i[2], c.n[0]*c.o[0]+c.n[1]*c.o[1]+c.n[2]*c.o[2]]
      .some((x) => Math.abs(x - 1e-4) < 1e-5) || (a && Math.abs(a.thetaH - materials.model.thetaMaxRad) < 1e-4);
    if (nearEdge) { ++skipped; return; }
    if (!!a !== gpu[k].valid) { ++validMismatch; return; }
    if (!a) return;
    const fd = evalMixture(materials.bases, materials.model, c.weights, a, false);
    const fs = evalMixture(materials.bases, materials.model, c.weights, a, true);
    for (let ch = 0; ch < 3; ++ch) {
      const cpuD = fd[ch] - fs[ch], cpuS = fs[ch];
      maxRel = Math.max(maxRel, Math.abs(gpu[k].diffuse[ch] - cpuD) / Math.max(Math.abs(cpuD), 1e-3),
        Math.abs(gpu[k].specular[ch] - cpuS) / Math.max(Math.abs(cpuS), 1e-3));
    }
    ++compared;
  });
  return { maxRel, validMismatch, compared, skipped };
}

// The point light's radiance at the given vertices by brdf.ts, through the viewer's state:
// f(i, o) kappa (n.i) / r^2, then exposure and sRGB as the shader's output.
function shadingAt(viewer, ids) {
  const state = viewer.getState();
  const { bases, model } = viewer.model.materials;
  const mesh = viewer.model.mesh;
  const nw = mesh.weights.length / mesh.numVertices;
  const scale = 2 ** state.exposureEv;
  const encode = (v) => {
    const c = Math.min(1, Math.max(0, v));
    return 255 * (c <= 0.0031308 ? 12.92 * c : 1.055 * c ** (1 / 2.4) - 0.055);
  };
  return ids.map((id) => {
    const pv = viewer.projectVertex(id);
    if (!pv) return null;
    const p = pv.positionInWorld;
    const d = state.lightPosition.map((v, k) => v - p[k]);
    const r2 = d[0] ** 2 + d[1] ** 2 + d[2] ** 2;
    const i = d.map((v) => v / Math.sqrt(r2));
    const oRaw = state.cameraPosition.map((v, k) => v - p[k]);
    const o = oRaw.map((v) => v / Math.hypot(...oRaw));
    const a = makeBrdfAngles(pv.normalInWorld, i, o);
    const w = Array.from(mesh.weights.subarray(nw * id, nw * id + nw));
    const f = a ? evalMixture(bases, model, w, a) : [0, 0, 0];
    const expected = f.map((v, c) => encode(v * state.lightIntensity[c] * (a ? a.cosI : 0) / r2 * scale));
    return { x: pv.x, y: pv.y, facing: pv.facing, expected };
  });
}

// Radiance at the given vertices under the uniform 'furnace' environment by brute force: the
// integral of f(i, o) L (n.i) over n's hemisphere on a 32 x 64 grid, through brdf.ts.
function furnaceAt(viewer, ids, radiance) {
  const state = viewer.getState();
  const { bases, model } = viewer.model.materials;
  const mesh = viewer.model.mesh;
  const nw = mesh.weights.length / mesh.numVertices;
  const encode = (v) => {
    const c = Math.min(1, Math.max(0, v));
    return 255 * (c <= 0.0031308 ? 12.92 * c : 1.055 * c ** (1 / 2.4) - 0.055);
  };
  const rows = 32, cols = 64;
  return ids.map((id) => {
    const pv = viewer.projectVertex(id);
    if (!pv) return null;
    const n = pv.normalInWorld;
    const oRaw = state.cameraPosition.map((v, k) => v - pv.positionInWorld[k]);
    const o = oRaw.map((v) => v / Math.hypot(...oRaw));
    // A frame around n.
    const a = Math.abs(n[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
    const t = [a[1] * n[2] - a[2] * n[1], a[2] * n[0] - a[0] * n[2], a[0] * n[1] - a[1] * n[0]];
    const tl = Math.hypot(...t);
    const tu = t.map((v) => v / tl);
    const b = [n[1] * tu[2] - n[2] * tu[1], n[2] * tu[0] - n[0] * tu[2], n[0] * tu[1] - n[1] * tu[0]];
    const w = Array.from(mesh.weights.subarray(nw * id, nw * id + nw));
    const sum = [0, 0, 0];
    for (let r = 0; r < rows; ++r) {
      const th = ((r + 0.5) / rows) * (Math.PI / 2);
      const dOmega = (Math.PI / 2 / rows) * ((2 * Math.PI) / cols) * Math.sin(th);
      for (let c = 0; c < cols; ++c) {
        const ph = ((c + 0.5) / cols) * 2 * Math.PI;
        const i = [0, 1, 2].map((k) => Math.sin(th) * (Math.cos(ph) * tu[k] + Math.sin(ph) * b[k]) + Math.cos(th) * n[k]);
        const angles = makeBrdfAngles(n, i, o);
        if (!angles) continue;
        const f = evalMixture(bases, model, w, angles);
        for (let k = 0; k < 3; ++k) sum[k] += f[k] * radiance * angles.cosI * dOmega;
      }
    }
    return { x: pv.x, y: pv.y, facing: pv.facing, expected: sum.map((v) => encode(v * 2 ** state.exposureEv)) };
  });
}

function badInputErrors(files) {
  const messages = [];
  const attempt = (f) => { try { loadNativeModel(f); messages.push(''); } catch (e) { messages.push(String(e.message)); } };
  attempt({ ...files, mesh: files.mesh.slice(0, files.mesh.byteLength - 1000) });
  attempt({ ...files, materials: files.materials.replace('svbrdf.basis.v1', 'svbrdf.basis.v0') });
  const m = JSON.parse(files.materials);
  m.bases[0].specular.pop();
  attempt({ ...files, materials: JSON.stringify(m) });
  return messages;
}

(async () => {
  try {
    const files = await fetchModel();
    const viewer = mountViewer(document.getElementById('app'), files);
    window.__viewer = viewer;
    window.__grab = () => {
      const p = viewer.capturePixels();
      return { width: p.width, height: p.height, data: toBase64(p.pixels) };
    };
    window.__project = (ids) => ids.map((i) => viewer.projectVertex(i));
    window.__brdfCheck = (count) => brdfCheck(viewer.model.materials, count);
    window.__shadingAt = (ids) => shadingAt(viewer, ids);
    window.__furnaceAt = (ids, radiance) => furnaceAt(viewer, ids, radiance);
    window.__badInputErrors = () => badInputErrors(files);
    window.__ready = true;
  } catch (e) {
    window.__error = String((e && e.stack) || e);
  }
})();
`;

const kPageHtml = `<!doctype html>
<html><head><meta charset="utf-8"><title>viewer test</title>
<style>html, body { margin: 0; background: #111; } #app { width: ${kWidth}px; height: ${kHeight}px; }</style>
</head><body><div id="app"></div><script type="module" src="/page.js"></script></body></html>`;

async function bundlePage(dir) {
  await build({
    stdin: { contents: kPageEntry, resolveDir: kWebDir, loader: 'ts', sourcefile: 'viewer_test_page.ts' },
    bundle: true,
    format: 'esm',
    outfile: join(dir, 'page.js'),
    logLevel: 'warning',
  });
  writeFileSync(join(dir, 'index.html'), kPageHtml);
}

// Serves the page and the model's files (those names only) on 127.0.0.1 at a free port.
function serve(pageDir, resultDir) {
  const modelFiles = ['mesh.ply', 'materials.json', 'flash.json', 'sparse/images.txt'];
  const server = createServer((req, res) => {
    const url = new URL(req.url, 'http://localhost');
    let path = null;
    let type = 'application/octet-stream';
    if (url.pathname === '/favicon.ico') {
      res.writeHead(204).end();
      return;
    }
    if (url.pathname === '/') [path, type] = [join(pageDir, 'index.html'), 'text/html'];
    else if (url.pathname === '/page.js') [path, type] = [join(pageDir, 'page.js'), 'text/javascript'];
    else if (url.pathname.startsWith('/model/') && modelFiles.includes(url.pathname.slice(7))) {
      path = join(resultDir, url.pathname.slice(7));
    }
    if (!path || !existsSync(path)) {
      res.writeHead(404).end();
      return;
    }
    res.writeHead(200, { 'content-type': type }).end(readFileSync(path));
  });
  return new Promise((done) => server.listen(0, '127.0.0.1', () => done(server)));
}

// ------------------------------------------------------------------------------------------
// The data, read here independently of the viewer's parser

// mesh.ply as the pipeline writes it: binary little-endian, float vertex properties.
function readPlyVertices(path) {
  const bytes = readFileSync(path);
  const end = bytes.indexOf('end_header\n');
  check(end > 0, `${path}: no end_header`);
  const header = bytes.subarray(0, end).toString('latin1').split('\n');
  check(header.some((l) => l.startsWith('format binary_little_endian')),
    `${path}: the test reads binary_little_endian only`);
  const props = [];
  let count = 0;
  let inVertex = false;
  for (const line of header) {
    const w = line.trim().split(/\s+/);
    if (w[0] === 'element') {
      inVertex = w[1] === 'vertex';
      if (inVertex) count = Number(w[2]);
    } else if (w[0] === 'property' && inVertex) {
      check(w[1] === 'float', `${path}: the test reads float vertex properties only, got ${w[1]}`);
      props.push(w[2]);
    }
  }
  const view = new DataView(bytes.buffer, bytes.byteOffset + end + 'end_header\n'.length);
  const column = (name) => {
    const p = props.indexOf(name);
    const out = new Float64Array(count);
    if (p < 0) return null;
    for (let v = 0; v < count; ++v) out[v] = view.getFloat32(4 * (v * props.length + p), true);
    return out;
  };
  const weights = [];
  for (let b = 0; column(`w${b}`); ++b) weights.push(column(`w${b}`));
  return { count, x: column('x'), y: column('y'), z: column('z'), weights };
}

// Mean of the photos' up vectors, -(row 1 of R), from images.txt.
function meanPhotoUp(path) {
  const lines = readFileSync(path, 'utf8').split('\n').filter((l) => !l.startsWith('#'));
  const up = [0, 0, 0];
  for (let i = 0; i < lines.length; i += 2) {
    const w = lines[i].trim().split(/\s+/).map(Number);
    if (w.length < 9) continue;
    let [, qw, qx, qy, qz] = w;
    const n = Math.hypot(qw, qx, qy, qz);
    [qw, qx, qy, qz] = [qw / n, qx / n, qy / n, qz / n];
    const row1 = [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)];
    for (let k = 0; k < 3; ++k) up[k] -= row1[k];
  }
  const len = Math.hypot(...up);
  return up.map((v) => v / len);
}

const srgb8 = (v) => Math.round(255 * (v <= 0.0031308 ? 12.92 * v : 1.055 * v ** (1 / 2.4) - 0.055));
const linear = (c8) => { const c = c8 / 255; return c <= 0.04045 ? c / 12.92 : ((c + 0.055) / 1.055) ** 2.4; };

// ------------------------------------------------------------------------------------------
// Pictures

async function grab(page) {
  const r = await page.evaluate(() => window.__grab());
  check(r.width === kWidth && r.height === kHeight, `canvas is ${r.width}x${r.height}, expected ${kWidth}x${kHeight}`);
  return Buffer.from(r.data, 'base64');
}

// Object pixels: those not of the flat background; interior ones have their 4 neighbours too.
function objectMask(img) {
  const mask = new Uint8Array(kWidth * kHeight);
  for (let p = 0; p < mask.length; ++p) {
    mask[p] = [0, 1, 2].some((c) => Math.abs(img[4 * p + c] - kBackground[c]) > 2) ? 1 : 0;
  }
  const interior = new Uint8Array(mask.length);
  for (let y = 1; y + 1 < kHeight; ++y) {
    for (let x = 1; x + 1 < kWidth; ++x) {
      const p = y * kWidth + x;
      interior[p] = mask[p] & mask[p - 1] & mask[p + 1] & mask[p - kWidth] & mask[p + kWidth];
    }
  }
  return { mask, interior };
}

// Mean absolute difference (8-bit units, averaged over channels) over the pixels of `mask`.
function meanDiff(a, b, mask) {
  let sum = 0, n = 0;
  for (let p = 0; p < mask.length; ++p) {
    if (!mask[p]) continue;
    for (let c = 0; c < 3; ++c) sum += Math.abs(a[4 * p + c] - b[4 * p + c]);
    n += 3;
  }
  return n ? sum / n : 0;
}

// Solves the small symmetric system A x = b (Gaussian elimination); null when singular.
function solve(A, b) {
  const n = b.length;
  const M = A.map((row, i) => [...row, b[i]]);
  for (let i = 0; i < n; ++i) {
    let p = i;
    for (let r = i + 1; r < n; ++r) if (Math.abs(M[r][i]) > Math.abs(M[p][i])) p = r;
    if (Math.abs(M[p][i]) < 1e-12) return null;
    [M[i], M[p]] = [M[p], M[i]];
    for (let r = 0; r < n; ++r) {
      if (r === i) continue;
      const f = M[r][i] / M[i][i];
      for (let k = i; k <= n; ++k) M[r][k] -= f * M[i][k];
    }
  }
  return M.map((row, i) => row[n] / row[i]);
}

// Subsets of 1..4 of the indices 0..n-1: in 3D the nearest point of a convex hull lies in the
// hull of at most 4 of its points (Caratheodory).
function smallSubsets(n) {
  const out = [];
  const grow = (start, subset) => {
    if (subset.length) out.push(subset);
    if (subset.length === 4) return;
    for (let i = start; i < n; ++i) grow(i + 1, [...subset, i]);
  };
  grow(0, []);
  return out;
}

// Distance in linear RGB from c to the convex hull of `points`, exactly: the least-squares
// blend on each small subset's affine hull, kept when its weights are all >= 0.
function hullDistance(c, points, subsets = smallSubsets(points.length)) {
  let best = Infinity;
  for (const subset of subsets) {
    const p0 = points[subset[0]];
    const edges = subset.slice(1).map((i) => points[i].map((v, k) => v - p0[k]));
    const rhs = c.map((v, k) => v - p0[k]);
    let w = [];
    if (edges.length) {
      const A = edges.map((a) => edges.map((b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2]));
      w = solve(A, edges.map((a) => a[0] * rhs[0] + a[1] * rhs[1] + a[2] * rhs[2]));
      if (!w || w.some((x) => x < 0) || w.reduce((s, x) => s + x, 0) > 1) continue;
    }
    const r = rhs.map((v, k) => v - edges.reduce((s, e, j) => s + w[j] * e[k], 0));
    best = Math.min(best, Math.hypot(...r));
  }
  return best;
}

// ------------------------------------------------------------------------------------------
// Checks

// Each check takes the context `t`: page, mesh (readPlyVertices), bases (materials.json),
// resultDir, report (lines printed on success), save(name) and click(testId); the object
// masks (t.mask, t.interior) come from checkCoverage.

// 1. Errors name the file and what is wrong.
async function checkErrors(t) {
  const errors = await t.page.evaluate(() => window.__badInputErrors());
  check(/mesh\.ply.*(truncated|ends)/.test(errors[0]), `truncated mesh.ply gave "${errors[0]}"`);
  check(/materials\.json.*format/.test(errors[1]), `wrong format string gave "${errors[1]}"`);
  check(/materials\.json.*specular has \d+ entries/.test(errors[2]), `short table gave "${errors[2]}"`);
  t.report.push('errors name the file and field');
}

// 2. The shader's BRDF is brdf.cc's (through brdf.ts, its port), to float32 precision.
async function checkBrdf(t) {
  const probe = await t.page.evaluate(() => window.__brdfCheck(4000));
  check(probe.validMismatch === 0, `${probe.validMismatch} BRDF cases accepted by one side and rejected by the other`);
  check(probe.compared > 1000, `only ${probe.compared} BRDF cases compared`);
  check(probe.maxRel < 2e-3, `GPU BRDF differs from brdf.ts by ${probe.maxRel.toExponential(2)} (relative; limit 2e-3)`);
  t.report.push(`GPU BRDF = brdf.ts on ${probe.compared} cases, max relative difference ${probe.maxRel.toExponential(2)}`);
}

// 3. Not blank: the object covers a sensible part of the frame and is shaded. Sets the masks
// (from the normals view, whose background is exactly the flat colour).
async function checkCoverage(t) {
  await t.click('view-normals');
  t.normals = await grab(t.page);
  Object.assign(t, objectMask(t.normals));
  const covered = t.mask.reduce((a, b) => a + b, 0) / t.mask.length;
  check(covered > 0.05 && covered < 0.9, `object covers ${(100 * covered).toFixed(1)}% of the canvas (expected 5-90%)`);
  await t.click('view-full');
  const full = await grab(t.page);
  await t.save('full_point');
  let sum = 0, sum2 = 0, n = 0;
  for (let p = 0; p < t.mask.length; ++p) {
    if (!t.interior[p]) continue;
    const l = (full[4 * p] + full[4 * p + 1] + full[4 * p + 2]) / 3;
    sum += l;
    sum2 += l * l;
    ++n;
  }
  const mean = sum / n, std = Math.sqrt(Math.max(0, sum2 / n - mean * mean));
  check(mean > 15 && std > 5, `object pixels mean ${mean.toFixed(1)}, std ${std.toFixed(1)} (8-bit): blank or flat`);
  t.report.push(`coverage ${(100 * covered).toFixed(1)}%, full view mean ${mean.toFixed(1)} std ${std.toFixed(1)}`);
}

// 4. Normals view: unit normals facing the camera.
async function checkNormals(t) {
  const state = await t.page.evaluate(() => window.__viewer.getState());
  const camDir = state.cameraPosition.map((v) => v / Math.hypot(...state.cameraPosition));
  let unit = 0, facing = 0, count = 0;
  for (let p = 0; p < t.mask.length; ++p) {
    if (!t.interior[p]) continue;
    const nrm = [0, 1, 2].map((c) => (t.normals[4 * p + c] / 255) * 2 - 1);
    if (Math.abs(Math.hypot(...nrm) - 1) < 0.03) ++unit;
    if (nrm[0] * camDir[0] + nrm[1] * camDir[1] + nrm[2] * camDir[2] > -0.05) ++facing;
    ++count;
  }
  check(unit / count > 0.98, `only ${(100 * unit / count).toFixed(1)}% of normals-view pixels decode to unit normals`);
  check(facing / count > 0.95, `only ${(100 * facing / count).toFixed(1)}% of normals face the camera`);
  const pct = (k) => (100 * k / count).toFixed(1);
  t.report.push(`normals view: ${pct(unit)}% unit, ${pct(facing)}% facing the camera`);
}

// 5. Upright: the photos' mean up (from images.txt, read here) points up on the screen,
// measured between the centroids of the lowest and the highest 2% of the vertices.
async function checkUpright(t) {
  const images = join(t.resultDir, 'sparse/images.txt');
  if (!existsSync(images)) return;
  const up = meanPhotoUp(images);
  const { mesh } = t;
  const height = Array.from({ length: mesh.count },
    (_, v) => [mesh.x[v] * up[0] + mesh.y[v] * up[1] + mesh.z[v] * up[2], v]);
  height.sort((a, b) => a[0] - b[0]);
  const k = Math.max(1, Math.floor(mesh.count * 0.02));
  const centroid = async (ids) => {
    const pts = (await t.page.evaluate((i) => window.__project(i), ids)).filter(Boolean);
    return [pts.reduce((s, p) => s + p.x, 0) / pts.length, pts.reduce((s, p) => s + p.y, 0) / pts.length];
  };
  const bottom = await centroid(height.slice(0, k).map((h) => h[1]));
  const top = await centroid(height.slice(-k).map((h) => h[1]));
  const tilt = (Math.atan2(top[0] - bottom[0], bottom[1] - top[1]) * 180) / Math.PI;
  check(Math.abs(tilt) < 20, `the photos' up points ${tilt.toFixed(1)} degrees from screen up (limit 20)`);
  t.report.push(`the photos' mean up is ${tilt.toFixed(1)} degrees from screen up (the viewer stands on photos_up.ts's up)`);
}

// 6. Albedo view: at pixels of vertices where one basis has >= 99% of the weight, the colour
// is that basis's diffuse albedo (8-bit sRGB, +-3: quantisation and interpolation towards
// neighbouring vertices); and every interior pixel lies in the convex hull of the albedos.
async function checkAlbedo(t) {
  await t.click('view-albedo');
  const albedo = await grab(t.page);
  await t.save('albedo');
  const { mesh, bases } = t;
  let checkedBases = 0;
  const figures = [];
  for (let b = 0; b < mesh.weights.length; ++b) {
    const ids = [];
    for (let v = 0; v < mesh.count; ++v) if (mesh.weights[b][v] >= 0.99) ids.push(v);
    const sample = ids.filter((_, i) => i % Math.max(1, Math.floor(ids.length / 800)) === 0);
    const projected = await t.page.evaluate((i) => window.__project(i), sample);
    const want = bases[b].diffuse.map(srgb8);
    let match = 0, seen = 0;
    for (const p of projected) {
      if (!p || p.facing < 0.5) continue;
      const px = Math.floor(p.x) + Math.floor(p.y) * kWidth;
      if (!t.interior[px]) continue;
      ++seen;
      if ([0, 1, 2].every((c) => Math.abs(albedo[4 * px + c] - want[c]) <= 3)) ++match;
    }
    figures.push(`${bases[b].name} ${match}/${seen}`);
    if (seen < 20) continue; // this basis hardly shows from here
    ++checkedBases;
    check(match / seen > 0.6, `albedo view at ${bases[b].name}-dominated vertices matches rho_d ` +
      `[${want}] at only ${match} of ${seen} pixels`);
  }
  check(checkedBases > 0 || bases.length === 1, 'no basis dominates any visible vertex: the albedo check compared nothing');
  const rhos = bases.map((x) => x.diffuse);
  const subsets = smallSubsets(rhos.length);
  let inHull = 0, count = 0;
  for (let p = 0; p < t.mask.length; p += 7) { // a subsample keeps the hull fits fast
    if (!t.interior[p]) continue;
    ++count;
    if (hullDistance([0, 1, 2].map((c) => linear(albedo[4 * p + c])), rhos, subsets) < 0.01) ++inHull;
  }
  const inHullPct = (100 * inHull / count).toFixed(1);
  check(inHull / count > 0.98, `only ${inHullPct}% of albedo pixels are blends of the bases' albedos`);
  t.report.push(`albedo at dominant vertices ${figures.join(', ')}; ${inHullPct}% in the albedo hull`);
}

// 7. Moving the light changes the picture: through the API, then by a shift-drag (which must
// leave the camera alone).
async function checkLightMoves(t) {
  const { page } = t;
  await t.click('view-full');
  await page.evaluate(() => window.__viewer.setLightDirection(-40, 35));
  const lightA = await grab(page);
  await page.evaluate(() => window.__viewer.setLightDirection(80, 10));
  const lightB = await grab(page);
  await t.save('full_point_moved');
  const moved = meanDiff(lightA, lightB, t.mask);
  check(moved > 10, `moving the light 120 degrees changed the object by ${moved.toFixed(2)} (8-bit mean; expected > 10)`);
  const before = await page.evaluate(() => window.__viewer.getState());
  await page.keyboard.down('Shift');
  await page.mouse.move(kWidth * 0.3, kHeight * 0.5);
  await page.mouse.down();
  await page.mouse.move(kWidth * 0.55, kHeight * 0.4, { steps: 6 });
  await page.mouse.up();
  await page.keyboard.up('Shift');
  const after = await page.evaluate(() => window.__viewer.getState());
  const angle = (a, b) => {
    const cos = a.reduce((s, v, k) => s + v * b[k], 0) / Math.hypot(...a) / Math.hypot(...b);
    return (Math.acos(Math.min(1, cos)) * 180) / Math.PI;
  };
  const dragged = angle(before.lightPosition, after.lightPosition);
  check(dragged > 20,
    `a shift-drag over a quarter of the canvas moved the light ${dragged.toFixed(1)} degrees (expected > 20)`);
  check(angle(before.cameraPosition, after.cameraPosition) < 0.01, 'a shift-drag moved the camera too');
  const lightC = await grab(page);
  const draggedDiff = meanDiff(lightB, lightC, t.mask);
  check(draggedDiff > 3, `the shift-drag changed the object by ${draggedDiff.toFixed(2)} (expected > 3)`);
  t.report.push(`light moved: image change ${moved.toFixed(1)} (API); a drag turned it ${dragged.toFixed(0)} deg, ` +
    `image change ${draggedDiff.toFixed(1)}`);
}

// 8. The full view at vertices equals brdf.ts's point-light radiance there (shadows off): the
// viewer's light, camera and frame transforms end to end. Pixel centres are not vertices, so
// single pixels differ where the shading varies fast; the median must not.
async function checkShading(t) {
  await t.click('shadows');
  await t.page.evaluate(() => window.__viewer.setLightDirection(-20, 30));
  const shaded = await grab(t.page);
  const expected = await t.page.evaluate((i) => window.__shadingAt(i), vertexSample(t, 3000));
  await t.click('shadows');
  const { median, p90, count } = compareAtVertices(t, shaded, expected);
  check(median <= 4,
    `full view differs from brdf.ts at vertices by a median ${median.toFixed(1)} (8-bit, max over RGB; limit 4)`);
  t.report.push(`point light vs brdf.ts at ${count} vertices: median difference ${median.toFixed(1)}, ` +
    `90th percentile ${p90.toFixed(1)} (8-bit)`);
}

// Every k-th vertex, about `count` of them.
function vertexSample(t, count) {
  const every = Math.max(1, Math.floor(t.mesh.count / count));
  return Array.from({ length: Math.floor(t.mesh.count / every) }, (_, k) => k * every);
}

// Per vertex facing the camera (cos > 0.5) at an interior pixel: the largest channel difference
// between `picture` there and `expected` (8-bit).
function compareAtVertices(t, picture, expected) {
  const errors = [];
  for (const s of expected) {
    if (!s || s.facing < 0.5) continue;
    const px = Math.floor(s.x) + Math.floor(s.y) * kWidth;
    if (!t.interior[px]) continue;
    errors.push(Math.max(...[0, 1, 2].map((c) => Math.abs(picture[4 * px + c] - s.expected[c]))));
  }
  check(errors.length > 100, `only ${errors.length} vertices to compare the picture at`);
  errors.sort((a, b) => a - b);
  return { median: errors[errors.length >> 1], p90: errors[Math.floor(0.9 * errors.length)], count: errors.length };
}

// 9. Under the uniform furnace, the full view at vertices equals the hemisphere integral of
// brdf.ts (the environment's SH diffuse and sampled specular, end to end). The per-pixel
// sample rotation adds noise, hence the median.
async function checkFurnace(t) {
  await t.click('view-full');
  await t.click('env-furnace');
  const picture = await grab(t.page);
  await t.save('env_furnace');
  const radiance = 0.8; // environments.ts 'furnace'
  const expected = await t.page.evaluate(([i, r]) => window.__furnaceAt(i, r), [vertexSample(t, 1500), radiance]);
  const { median, p90, count } = compareAtVertices(t, picture, expected);
  check(median <= 4,
    `furnace view differs from the hemisphere integral of brdf.ts by a median ${median.toFixed(1)} (8-bit; limit 4)`);
  t.report.push(`furnace vs brute-force integral at ${count} vertices: median difference ${median.toFixed(1)}, ` +
    `90th percentile ${p90.toFixed(1)} (8-bit)`);
  await t.click('light-point');
}

// 10. Every view and light mode, chosen on the panel, gives its own picture.
async function checkViewsDiffer(t) {
  await t.page.evaluate(() => window.__viewer.setLightDirection(-40, 35)); // in front again
  const pictures = [];
  const views = ['full', 'albedo', 'normals', 'specular', 'weights', ...t.bases.map((_, b) => `basis-${b}`)];
  for (const v of views) {
    await t.click(`view-${v}`);
    pictures.push([`view-${v}`, await grab(t.page)]);
    await t.save(`view_${v}`);
  }
  await t.click('view-full');
  await t.click('light-flash');
  pictures.push(['light-flash', await grab(t.page)]);
  await t.save('light_flash');
  for (const env of ['studio', 'sky', 'overcast', 'furnace']) {
    await t.click(`env-${env}`);
    pictures.push([`env-${env}`, await grab(t.page)]);
    await t.save(`env_${env}`);
  }
  let closest = [Infinity, '', ''];
  for (let i = 0; i < pictures.length; ++i) {
    for (let j = i + 1; j < pictures.length; ++j) {
      const d = meanDiff(pictures[i][1], pictures[j][1], t.interior);
      if (d < closest[0]) closest = [d, pictures[i][0], pictures[j][0]];
    }
  }
  const [d, a, b] = closest;
  check(d > 1.5, `${a} and ${b} differ by only ${d.toFixed(2)} (8-bit mean; expected > 1.5)`);
  t.report.push(`${pictures.length} views/modes pairwise distinct (closest ${a} vs ${b}: ${d.toFixed(1)})`);
}

// 11. The exposure slider scales linear radiance by 2^EV (-1 EV halves unclipped pixels), and
// the panel follows changes made through the API.
async function checkExposure(t) {
  await t.click('light-point');
  await t.click('view-full');
  const ev0 = await grab(t.page);
  await t.page.$eval('[data-testid="exposure"]', (el) => {
    el.value = '-1';
    el.dispatchEvent(new Event('input', { bubbles: true }));
  });
  const evMinus1 = await grab(t.page);
  let sum = 0, count = 0;
  for (let p = 0; p < t.mask.length; ++p) {
    if (!t.interior[p]) continue;
    for (let c = 0; c < 3; ++c) {
      const a = linear(ev0[4 * p + c]);
      if (a < 0.05 || a > 0.9) continue; // quantised near black, clipped near white
      sum += linear(evMinus1[4 * p + c]) / a;
      ++count;
    }
  }
  const ratio = sum / count;
  check(count > 1000 && Math.abs(ratio - 0.5) < 0.02,
    `-1 EV scaled linear radiance by ${ratio.toFixed(3)} over ${count} values (expected 0.5 +- 0.02)`);
  await t.page.evaluate(() => {
    window.__viewer.setExposure(0);
    window.__viewer.setLightMode('flash');
  });
  const synced = await t.page.evaluate(() => [
    document.querySelector('[data-testid="exposure"]').value,
    document.querySelector('[data-testid="light-flash"]').getAttribute('aria-pressed'),
  ]);
  check(synced[0] === '0' && synced[1] === 'true',
    `the panel did not follow API changes (exposure ${synced[0]}, flash pressed ${synced[1]})`);
  // The flash sits at the camera, offset by flash.json's position_in_cam_m.
  const state = await t.page.evaluate(() => window.__viewer.getState());
  const flashFile = join(t.resultDir, 'flash.json');
  const flash = existsSync(flashFile) ? JSON.parse(readFileSync(flashFile, 'utf8')) : {};
  const offset = Math.hypot(...(flash.position_in_cam_m ?? [0, 0, 0]));
  const gap = Math.hypot(...state.lightPosition.map((v, k) => v - state.cameraPosition[k]));
  check(Math.abs(gap - offset) <= 1e-6 + 1e-4 * offset,
    `the flash is ${gap} from the camera; flash.json puts it at ${offset}`);
  t.report.push(`-1 EV scales radiance by ${ratio.toFixed(3)}; the panel follows API changes; the flash is at the camera`);
}

// 12. On demand: no frames while nothing changes.
async function checkIdle(t) {
  await t.page.waitForTimeout(300);
  const frames0 = await t.page.evaluate(() => window.__viewer.framesRendered);
  await t.page.waitForTimeout(700);
  const frames1 = await t.page.evaluate(() => window.__viewer.framesRendered);
  check(frames1 === frames0, `${frames1 - frames0} frames rendered in 0.7 s of idling`);
  t.report.push('idle: 0 frames in 0.7 s');
}

// Frame times (printed; bounded only against pathologies).
async function measureFrames(t) {
  await t.click('light-env');
  const envTiming = await t.page.evaluate(() => window.__viewer.measureFrameTime(6));
  await t.click('light-point');
  const pointTiming = await t.page.evaluate(() => window.__viewer.measureFrameTime(6));
  check(pointTiming.medianMs < 3000 && envTiming.medianMs < 3000, 'frames take over 3 s');
  return { pointTiming, envTiming };
}

async function run(page, resultDir, saveDir, report) {
  const t = {
    page,
    resultDir,
    report,
    mesh: readPlyVertices(join(resultDir, 'mesh.ply')),
    bases: JSON.parse(readFileSync(join(resultDir, 'materials.json'), 'utf8')).bases,
    save: async (name) => {
      if (saveDir) await page.locator('#app').screenshot({ path: join(saveDir, `${name}.png`) });
    },
    click: async (testId) => {
      await page.click(`[data-testid="${testId}"]`);
      await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => r())));
    },
  };
  for (const stage of [checkErrors, checkBrdf, checkCoverage, checkNormals, checkUpright, checkAlbedo,
    checkLightMoves, checkShading, checkFurnace, checkViewsDiffer, checkExposure, checkIdle]) {
    await stage(t);
  }
  return measureFrames(t);
}

async function main() {
  const args = process.argv.slice(2);
  const saveAt = args.indexOf('--save');
  const saveDir = saveAt >= 0 ? resolve(args.splice(saveAt, 2)[1]) : null;
  const timeOnly = args.includes('--frame-time');
  if (timeOnly) args.splice(args.indexOf('--frame-time'), 1);
  if (args.length !== 1) {
    console.log('FAIL: usage: node tests/viewer_test.mjs RESULT_DIR [--save DIR] [--frame-time]');
    process.exit(1);
  }
  if (!existsSync(kChromium)) {
    console.log(`FAIL: ${kChromium} is missing (apt-get install chromium); the test drives it headless`);
    process.exit(1);
  }
  const resultDir = resolve(args[0]);
  for (const f of ['mesh.ply', 'materials.json']) {
    if (!existsSync(join(resultDir, f))) {
      console.log(`FAIL: ${join(resultDir, f)} is missing; pass a result directory`);
      process.exit(1);
    }
  }
  if (saveDir) mkdirSync(saveDir, { recursive: true });
  const pageDir = mkdtempSync(join(tmpdir(), 'viewer-test-'));
  let server = null, browser = null;
  const logs = [];
  try {
    await bundlePage(pageDir);
    server = await serve(pageDir, resultDir);
    browser = await chromium.launch({ executablePath: kChromium, args: kChromiumArgs });
    const page = await browser.newPage({ viewport: { width: kWidth, height: kHeight }, deviceScaleFactor: 1 });
    page.on('console', (m) => logs.push(`console.${m.type()}: ${m.text()}`));
    page.on('pageerror', (e) => logs.push(`pageerror: ${e.message}`));
    await page.goto(`http://127.0.0.1:${server.address().port}/`);
    await page.waitForFunction(() => window.__ready || window.__error, null, { timeout: 120000 });
    const error = await page.evaluate(() => window.__error);
    check(!error, `the page did not mount the viewer: ${error}`);
    const report = [];
    const t0 = Date.now();
    const { pointTiming, envTiming } = timeOnly
      ? await measureFrames({ page, click: (id) => page.click(`[data-testid="${id}"]`) })
      : await run(page, resultDir, saveDir, report);
    for (const line of report) console.log(`ok   ${line}`);
    const vertices = await page.evaluate(() => window.__viewer.model.mesh.numVertices);
    console.log(`frame time (${kWidth}x${kHeight}, ${vertices} vertices): point light ${pointTiming.medianMs.toFixed(1)} ms, ` +
      `environment ${envTiming.medianMs.toFixed(1)} ms (median)`);
    console.log(`GL renderer: ${pointTiming.renderer}`);
    console.log(`PASS viewer_test: ${report.length} check groups in ${((Date.now() - t0) / 1000).toFixed(0)} s`);
  } catch (e) {
    if (logs.length) console.log(logs.slice(-20).join('\n'));
    console.log(`FAIL: ${e instanceof TestFailure ? e.message : (e && e.stack) || e}`);
    process.exitCode = 1;
  } finally {
    if (browser) await browser.close();
    if (server) server.close();
    rmSync(pageDir, { recursive: true, force: true });
  }
}

main();
