// Bundles the web app (src/main.ts and what it imports, three.js and tus-js-client included)
// into OUT/app.js and copies the static files: the whole app is OUT/, which svbrdf-server serves
// (--web-dir). Nothing is fetched at build or run time.
// usage: node build.mjs [--out DIR] (default: dist)
import * as esbuild from 'esbuild';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const args = process.argv.slice(2);
const outIndex = args.indexOf('--out');
const out = path.resolve(outIndex >= 0 ? args[outIndex + 1] : path.join(here, 'dist'));
fs.mkdirSync(out, { recursive: true });
const bundle = (entry, outfile, sourcemap) =>
  esbuild.build({
    entryPoints: [path.join(here, entry)],
    bundle: true,
    format: 'esm',
    target: 'es2022',
    minify: true,
    sourcemap,
    outfile: path.join(out, outfile),
    logLevel: 'warning',
  });
await bundle('src/main.ts', 'app.js', true);
// The glTF preview (Google's <model-viewer>) is a page of its own: a large bundle only it needs.
await bundle('src/glb_preview.ts', 'glb_preview.js', false);
for (const file of fs.readdirSync(path.join(here, 'static'))) {
  fs.copyFileSync(path.join(here, 'static', file), path.join(out, file));
}
console.log(`web app built into ${out}`);
