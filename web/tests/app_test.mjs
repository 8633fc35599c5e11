// The web front-end in a real browser (Debian's Chromium, headless, driven by playwright-core)
// against a real svbrdf-server with a local worker: sign in (a wrong token first), upload the
// `small` capture through the page with one upload's connection cut (it must resume), watch the
// job to SUCCEEDED with one reload mid-job (the event list must come back whole, each event
// once), the progress bar never going back, then the viewer (not blank; moving the light changes
// it) and the exported glb in <model-viewer>. Writes screenshots to OUT. Prints the figures.
// usage: node app_test.mjs BASE_URL TOKEN PHOTOS_DIR OUT (app_test.sh starts the server)
import { chromium } from 'playwright-core';
import fs from 'node:fs';
import path from 'node:path';

const [base, token, photosDir, out] = process.argv.slice(2);
const fail = (message) => {
  console.error(`FAIL: ${message}`);
  process.exit(1);
};
const browser = await chromium.launch({
  executablePath: '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-gpu', '--disable-background-networking',
         '--disable-component-update', '--disable-sync', '--no-first-run',
         '--use-gl=angle', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
});
const timeout = setTimeout(() => fail('the whole test took longer than 25 minutes'), 25 * 60_000);
try {
  const page = await browser.newPage({ viewport: { width: 1200, height: 900 } });
  const consoleErrors = [];
  page.on('pageerror', (e) => consoleErrors.push(String(e)));

  // Sign in: a wrong token is refused with a message, the right one gets in.
  await page.goto(base + '/');
  await page.getByTestId('token-input').fill('svb_not_a_token');
  await page.getByTestId('sign-in').click();
  await page.waitForFunction(() => document.querySelector('[data-testid=sign-in-error]')?.textContent, null, { timeout: 10_000 });
  const wrongMessage = await page.getByTestId('sign-in-error').textContent();
  if (!/not valid/.test(wrongMessage)) fail(`a wrong token got "${wrongMessage}"`);
  await page.getByTestId('token-input').fill(token);
  await page.getByTestId('sign-in').click();
  await page.waitForURL(/#\/jobs/, { timeout: 10_000 });

  // Upload: the 5th photo's first PATCH is cut (the browser's request aborted); tus resumes it.
  await page.getByTestId('nav-new').click();
  const names = fs.readdirSync(photosDir).filter((n) => /\.jpe?g$/i.test(n)).sort();
  let patches = 0, cut = null;
  await page.route('**/v1/jobs/*/uploads/*', async (route) => {
    if (route.request().method() === 'PATCH' && ++patches === 5 && !cut) {
      cut = route.request().url();
      return route.abort('connectionreset');
    }
    return route.continue();
  });
  const t0 = Date.now();
  await page.getByTestId('file-input').setInputFiles(names.map((n) => path.join(photosDir, n)));
  await page.waitForFunction(
    (n) => document.querySelectorAll('[data-testid=photo-row][data-state=accepted]').length === n,
    names.length, { timeout: 120_000 });
  const uploadSeconds = (Date.now() - t0) / 1000;
  if (!cut) fail('no upload was cut');
  await page.waitForFunction(() => /register together/.test(
    document.querySelector('[data-testid=coverage]')?.textContent ?? ''), null, { timeout: 120_000 });
  const coverageText = await page.getByTestId('coverage-registered').textContent();
  await page.screenshot({ path: path.join(out, 'new_capture.png'), fullPage: false });
  await page.unroute('**/v1/jobs/*/uploads/*');
  await page.getByTestId('submit').click();
  await page.waitForURL(/#\/job\/\d+/, { timeout: 10_000 });
  const jobId = page.url().match(/#\/job\/(\d+)/)[1];

  // Watch: progress never goes back; one reload mid-job.
  const seen = [];
  let reloaded = false;
  for (let i = 0; i < 1200; i++) {
    const state = await page.getByTestId('job-state').textContent();
    const value = await page.evaluate(() => document.querySelector('[data-testid=job-progress]')?.value ?? 0);
    seen.push(value);
    if (!reloaded && /RUNNING/.test(state) && value > 0.3) {
      await page.reload();
      reloaded = true;
      await page.waitForFunction(() => document.querySelectorAll('[data-testid=job-events] li').length > 0);
      // Right after a reload the bar starts from the replayed events again: a new page, not a
      // step back; the check below is per page.
      seen.push('reload');
      continue;
    }
    if (/SUCCEEDED|FAILED|CANCELLED/.test(state)) break;
    await page.waitForTimeout(1000);
  }
  const state = await page.getByTestId('job-state').textContent();
  if (!/SUCCEEDED/.test(state)) fail(`the job ended ${state}`);
  if (!reloaded) fail('the job ended before the mid-job reload');
  const segments = seen.join(' ').split('reload').map((s) => s.trim().split(' ').filter(Boolean).map(Number));
  for (const segment of segments) {
    for (let k = 1; k < segment.length; k++) {
      if (segment[k] < segment[k - 1]) fail(`the progress bar went back: ${segment[k - 1]} -> ${segment[k]}`);
    }
  }
  // Every event once, in order, none missing (the job's own count).
  const seqs = await page.evaluate(() =>
    [...document.querySelectorAll('[data-testid=job-events] li')].map((li) => Number(li.dataset.seq)));
  const { job } = await (await fetch(`${base}/v1/jobs/${jobId}`, { headers: { Authorization: `Bearer ${token}` } })).json();
  const last = Number(job.lastEventSeq);
  if (seqs.length !== last || seqs.some((s, k) => s !== k + 1)) {
    fail(`the page shows ${seqs.length} events (${seqs.slice(0, 5)}...), the job has 1..${last}`);
  }
  await page.getByTestId('heldout').locator('img').first().waitFor({ timeout: 60_000 });
  await page.screenshot({ path: path.join(out, 'job.png'), fullPage: true });

  // The viewer: not blank, and moving the light changes the picture.
  await page.getByTestId('open-viewer').click();
  await page.waitForFunction(() => window.__viewer, null, { timeout: 120_000 });
  await page.waitForTimeout(500);
  const canvas = page.locator('[data-testid=viewer] canvas').first();
  const shotA = await canvas.screenshot();
  await page.screenshot({ path: path.join(out, 'viewer.png') });
  await page.evaluate(() => {
    window.__viewer.setLightMode('point');
    window.__viewer.setLightDirection(150, 20);
  });
  await page.waitForTimeout(500);
  const shotB = await canvas.screenshot();
  const stats = await page.evaluate(async ([a, b]) => {
    const decode = async (b64) => {
      const img = new Image();
      img.src = `data:image/png;base64,${b64}`;
      await img.decode();
      const c = document.createElement('canvas');
      c.width = img.width;
      c.height = img.height;
      const g = c.getContext('2d');
      g.drawImage(img, 0, 0);
      return g.getImageData(0, 0, c.width, c.height).data;
    };
    const da = await decode(a), db = await decode(b);
    let lit = 0, changed = 0;
    const bg = [da[0], da[1], da[2]];
    for (let i = 0; i < da.length; i += 4) {
      const d = Math.abs(da[i] - bg[0]) + Math.abs(da[i + 1] - bg[1]) + Math.abs(da[i + 2] - bg[2]);
      if (d > 30) lit++;
      if (Math.abs(da[i] - db[i]) + Math.abs(da[i + 1] - db[i + 1]) + Math.abs(da[i + 2] - db[i + 2]) > 30) changed++;
    }
    return { lit: lit / (da.length / 4), changed: changed / (da.length / 4) };
  }, [shotA.toString('base64'), shotB.toString('base64')]);
  if (stats.lit < 0.02) fail(`the viewer's canvas is blank (${(100 * stats.lit).toFixed(1)}% of pixels differ from the background)`);
  if (stats.changed < 0.01) fail(`moving the light changed only ${(100 * stats.changed).toFixed(2)}% of the pixels`);
  fs.writeFileSync(path.join(out, 'viewer_a.png'), shotA);
  fs.writeFileSync(path.join(out, 'viewer_b.png'), shotB);

  // The exported glb in Google's <model-viewer>.
  await page.goto(`${base}/glb_preview.html#${jobId}`);
  await page.waitForFunction(() => document.body.dataset.loaded === 'true', null, { timeout: 120_000 });
  await page.waitForTimeout(1000);
  await page.locator('#model').screenshot({ path: path.join(out, 'glb_preview.png') });

  if (consoleErrors.length) fail(`page errors: ${consoleErrors.join('; ')}`);
  console.log(`web app: signed in (a wrong token refused: "${wrongMessage.slice(0, 60)}..."); ` +
              `${names.length} photos uploaded through the page in ${uploadSeconds.toFixed(1)} s with ` +
              `one cut upload resumed (${cut.replace(/^.*uploads\//, 'uploads/').slice(0, 24)}...); ${coverageText}`);
  console.log(`job ${jobId} SUCCEEDED; ${seqs.length} events, each once after a reload mid-job; ` +
              `progress never went back (${segments.map((s) => s.length).join('+')} samples)`);
  console.log(`viewer: ${(100 * stats.lit).toFixed(1)}% of the canvas lit, moving the light changed ` +
              `${(100 * stats.changed).toFixed(1)}%; glb shown by model-viewer; screenshots in ${out}`);
} catch (error) {
  fail(error.stack || String(error));
} finally {
  clearTimeout(timeout);
  await browser.close();
}
