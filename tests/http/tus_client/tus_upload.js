// Uploads every photo of a folder into a new job of svbrdf-server's HTTP API with tus-js-client
// itself, cuts the first photo's upload at 40% and resumes it from the server's offset, checks
// that the job holds every photo complete with the right sha256, and commits it. Prints one
// summary line; exits non-zero with the reason on any failure.
// usage: node tus_upload.js BASE_URL TOKEN PHOTOS_DIR
'use strict';
const fs = require('fs');
const path = require('path');
const { fail, sha256Hex, client } = require('./client');

const [base, token, photosDir] = process.argv.slice(2);
const { auth, api, upload } = client(base, token);

async function main() {
  const names = fs.readdirSync(photosDir).filter((n) => /\.(jpe?g|png|tiff?|exr)$/i.test(n)).sort();
  if (names.length === 0) fail(`no photos in ${photosDir}`);
  const job = await api('POST', '/v1/jobs', { name: 'tus-js-client' });
  const started = Date.now();
  let bytesTotal = 0;
  let resumedAt = -1;
  let firstProgressAfterResume = -1;
  for (const [i, name] of names.entries()) {
    const bytes = fs.readFileSync(path.join(photosDir, name));
    bytesTotal += bytes.length;
    if (i > 0) {
      await upload(job.jobId, name, bytes);
      continue;
    }
    // Cut at 40% (between 4 KiB chunks), then resume from the server's offset with the URL.
    const url = await upload(job.jobId, name, bytes, { chunkSize: 4096 }, 0.4);
    const head = await fetch(url, { method: 'HEAD', headers: { ...auth, 'Tus-Resumable': '1.0.0' } });
    resumedAt = Number(head.headers.get('upload-offset'));
    if (!(resumedAt > 0 && resumedAt < bytes.length)) fail(`cut upload left offset ${resumedAt} of ${bytes.length}`);
    await upload(job.jobId, name, bytes, {
      uploadUrl: url,
      onProgress(sent) {
        if (firstProgressAfterResume < 0) firstProgressAfterResume = sent;
      },
    });
    if (firstProgressAfterResume < resumedAt) fail(`resume restarted at ${firstProgressAfterResume}, not ${resumedAt}`);
  }
  const seconds = (Date.now() - started) / 1000;
  const got = await api('GET', `/v1/jobs/${job.jobId}?includePhotos=true`);
  const photos = got.photos || [];
  if (photos.length !== names.length) fail(`the job holds ${photos.length} photos, not ${names.length}`);
  for (const photo of photos) {
    const bytes = fs.readFileSync(path.join(photosDir, photo.name));
    const sha256 = sha256Hex(bytes);
    if (photo.sha256 !== sha256) fail(`${photo.name}: sha256 ${photo.sha256}, the file's is ${sha256}`);
    if (photo.committedBytes !== photo.sizeBytes || Number(photo.sizeBytes) !== bytes.length) {
      fail(`${photo.name}: ${photo.committedBytes} of ${photo.sizeBytes} bytes (file ${bytes.length})`);
    }
  }
  const committed = await api('POST', `/v1/jobs/${job.jobId}:commit`);
  if (committed.state !== 'QUEUED') fail(`committed job is ${committed.state}`);
  console.log(`tus-js-client ${require('tus-js-client/package.json').version}: ${names.length} photos, ` +
              `${(bytesTotal / 1e6).toFixed(1)} MB in ${seconds.toFixed(2)} s ` +
              `(${(bytesTotal / 1e6 / seconds).toFixed(1)} MB/s); photo 1 cut at ${resumedAt} bytes ` +
              `and resumed there; job ${job.jobId} QUEUED`);
}

main().catch((e) => fail(e.stack || String(e)));
