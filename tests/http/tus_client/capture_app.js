// A capture app against svbrdf-server's HTTP API: photos go into an open job one at a time with
// tus-js-client while an SSE stream of the job's events delivers each photo's verdict and the
// coverage summaries. A blurred photo, a dark one and a file that is no image must be flagged as
// soon as they arrive; the dark shot is retaken (tus termination, then the new photo). The back
// third of the walk-around (photos 11-20 of 30, which the simulator shoots counter-clockwise from
// photo 1) comes last: before it, the coverage must name the back of the object, between photos
// 10 and 21, and after it, no gap. The job is committed and must reach SUCCEEDED (the options
// stop the pipeline after mvs to keep the test short). Prints a summary; exits non-zero with the
// reason on any failure.
// usage: node capture_app.js BASE_URL TOKEN PHOTOS_DIR DARK_PHOTO BLURRED_PHOTO NOT_AN_IMAGE
'use strict';
const fs = require('fs');
const path = require('path');
const { fail, client } = require('./client');

const [base, token, photosDir, darkPhoto, blurredPhoto, notAnImage] = process.argv.slice(2);
const { auth, api, upload } = client(base, token);

// The job's events as they come (SSE), kept in `events`; `waiters` are resolved as they match.
function watch(jobId) {
  const events = [];
  const waiters = [];
  const controller = new AbortController();
  const done = (async () => {
    const reply = await fetch(`${base}/v1/jobs/${jobId}/events`, {
      headers: { ...auth, Accept: 'text/event-stream' },
      signal: controller.signal,
    });
    if (!reply.ok) fail(`event stream: ${reply.status}`);
    const decoder = new TextDecoder();
    let buffer = '';
    for await (const chunk of reply.body) {
      buffer += decoder.decode(chunk, { stream: true });
      let end;
      while ((end = buffer.indexOf('\n\n')) >= 0) {
        const frame = buffer.slice(0, end);
        buffer = buffer.slice(end + 2);
        const data = frame.split('\n').find((line) => line.startsWith('data: '));
        if (!data) continue;
        const event = JSON.parse(data.slice(6));
        event.receivedMs = Date.now();
        events.push(event);
        for (const w of waiters.filter((w) => w.match(event))) {
          waiters.splice(waiters.indexOf(w), 1);
          w.resolve(event);
        }
      }
    }
  })().catch((e) => {
    if (e.name !== 'AbortError') fail(`event stream: ${e}`);
  });
  const next = (match, seconds, what) =>
    new Promise((resolve) => {
      const seen = events.find(match);
      if (seen) return resolve(seen);
      const timer = setTimeout(() => fail(`no event for ${what} within ${seconds} s`), seconds * 1000);
      waiters.push({
        match,
        resolve: (event) => {
          clearTimeout(timer);
          resolve(event);
        },
      });
    });
  return { events, next, stop: () => controller.abort(), done };
}

const verdictOf = (name) => (e) => e.photo && e.photo.name === name && e.photo.verdict;

async function main() {
  const names = fs.readdirSync(photosDir).filter((n) => /\.jpe?g$/i.test(n)).sort();
  const held = names.pop();  // the retake of the dark shot
  const job = await api('POST', '/v1/jobs', {
    name: 'capture-app',
    options: { overridesJson: JSON.stringify({ pipeline: { stop_after: 'mvs' } }) },
  });
  const stream = watch(job.jobId);
  const delays = [];
  const send = async (name, bytes) => {
    const sent = Date.now();
    const url = await upload(job.jobId, name, bytes);
    const event = await stream.next(verdictOf(name), 20, `the verdict of ${name}`);
    delays.push(event.receivedMs - sent);
    return { url, verdict: event.photo.verdict };
  };
  // Waits for the summary of exactly `count` accepted photos (runs lag the uploads and skip
  // counts when photos arrive faster than COLMAP runs).
  const coverageOf = (count) =>
    stream.next((e) => e.coverage && e.coverage.photos === count, 180, `the coverage of ${count} photos`);
  const back = names.slice(10, 20);
  const front = names.filter((n) => !back.includes(n));
  let darkUrl = null;
  for (const [i, name] of front.entries()) {
    const { verdict } = await send(name, fs.readFileSync(path.join(photosDir, name)));
    if (!verdict.accepted) fail(`${name} rejected: ${verdict.reason}`);
    if (i === 5) {
      // Mid-capture: a shaken shot, one where the flash did not fire, and a file that is no photo.
      const blurred = await send('IMG_SHAKEN.jpg', fs.readFileSync(blurredPhoto));
      if (blurred.verdict.accepted || !/blurred/.test(blurred.verdict.reason)) {
        fail(`the blurred photo got ${JSON.stringify(blurred.verdict)}`);
      }
      await api('DELETE', `/v1/jobs/${job.jobId}/photos/IMG_SHAKEN.jpg`);
      const dark = await send('IMG_DARK.jpg', fs.readFileSync(darkPhoto));
      if (dark.verdict.accepted || !/black/.test(dark.verdict.reason)) {
        fail(`the dark photo got ${JSON.stringify(dark.verdict)}`);
      }
      darkUrl = dark.url;
      const text = await send('notes.jpg', fs.readFileSync(notAnImage));
      if (text.verdict.accepted || !/not a readable image/.test(text.verdict.reason)) {
        fail(`the non-image got ${JSON.stringify(text.verdict)}`);
      }
      await api('DELETE', `/v1/jobs/${job.jobId}/photos/notes.jpg`);
    }
  }
  // The retake: the dark shot goes (tus termination), the new one comes.
  const terminated = await fetch(darkUrl, { method: 'DELETE', headers: { ...auth, 'Tus-Resumable': '1.0.0' } });
  if (terminated.status !== 204) fail(`tus DELETE of the dark shot: ${terminated.status}`);
  const retake = await send(held, fs.readFileSync(path.join(photosDir, held)));
  if (!retake.verdict.accepted) fail(`the retake was rejected: ${retake.verdict.reason}`);

  // Two thirds shot: the back is missing, between photo 10 and photo 21 (or their registered
  // neighbours, should an end photo not register).
  const partial = (await coverageOf(front.length + 1)).coverage;
  const gap = (partial.gaps || [])[0];
  const number = (name) => Number((/IMG_(\d+)/.exec(name || '') || [])[1]);
  if (!gap || gap.side !== 'the back' || !(number(gap.after) >= 8 && number(gap.after) <= 10) ||
      !(number(gap.before) >= 21 && number(gap.before) <= 23)) {
    fail(`the coverage of ${partial.photos} photos does not name the back: ${JSON.stringify(partial)}`);
  }
  if (!(partial.advice || []).some((a) => /walk around the back/.test(a))) {
    fail(`no advice to walk around the back: ${JSON.stringify(partial.advice)}`);
  }
  for (const name of back) {
    const { verdict } = await send(name, fs.readFileSync(path.join(photosDir, name)));
    if (!verdict.accepted) fail(`${name} rejected: ${verdict.reason}`);
  }
  const whole = (await coverageOf(names.length + 1)).coverage;
  if ((whole.gaps || []).length !== 0 || whole.registered < names.length - 2) {
    fail(`the whole walk-around still has gaps or unregistered photos: ${JSON.stringify(whole)}`);
  }
  const summaries = stream.events.filter((e) => e.coverage).map((e) => e.coverage);

  const got = await api('GET', `/v1/jobs/${job.jobId}?includePhotos=true`);
  const photos = got.photos || [];
  if (photos.length !== names.length + 1) fail(`the job holds ${photos.length} photos, not ${names.length + 1}`);
  const rejected = photos.filter((p) => !(p.verdict && p.verdict.accepted));
  if (rejected.length) fail(`photos without an accepted verdict: ${rejected.map((p) => p.name)}`);
  const deletions = stream.events.filter((e) => e.photo && !e.photo.verdict).length;
  if (deletions !== 3) fail(`${deletions} deletion events, not 3`);

  await api('POST', `/v1/jobs/${job.jobId}:commit`);
  const end = await stream.next((e) => e.stateChange && ['SUCCEEDED', 'FAILED', 'CANCELLED'].includes(e.stateChange.to), 600, 'the end of the job');
  stream.stop();
  if (end.stateChange.to !== 'SUCCEEDED') fail(`the job ended ${end.stateChange.to}: ${end.stateChange.reason}`);
  delays.sort((a, b) => a - b);
  console.log(`capture app: ${names.length + 4} uploads one at a time, each verdict by SSE ` +
              `(median ${delays[delays.length >> 1]} ms, max ${delays[delays.length - 1]} ms from upload start); ` +
              `blurred, dark and non-image flagged at once, the dark shot retaken`);
  console.log(`coverage: ${summaries.length} summaries (registered ` +
              `${summaries.map((c) => `${c.registered || 0}/${c.photos || 0}`).join(' ')}); ` +
              `without the back: gap ${gap.fromDeg.toFixed(0)}-${gap.toDeg.toFixed(0)} deg ` +
              `between ${gap.after} and ${gap.before}, elevation ` +
              `${(partial.elevationMinDeg || 0).toFixed(0)}..${(partial.elevationMaxDeg || 0).toFixed(0)} deg; ` +
              `whole: ${whole.registered}/${whole.photos} registered, theta_h ` +
              `${(whole.thetaHP5Deg || 0).toFixed(0)}/${(whole.thetaHMedianDeg || 0).toFixed(0)}/` +
              `${(whole.thetaHP95Deg || 0).toFixed(0)} deg (p5/median/p95), highlights on ` +
              `${(100 * (whole.highlightFraction || 0)).toFixed(0)}% of the points`);
  console.log(`job ${job.jobId} SUCCEEDED`);
}

main().catch((e) => fail(e.stack || String(e)));
