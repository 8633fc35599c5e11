// One job: a progress bar over the whole job that only moves forward (the worker's job_fraction,
// weighted by the stages' typical cost; the page keeps the largest it saw), the stage and its
// message, the log tail, every event in order (replayed from the first on each visit, so a
// reload loses and repeats nothing), and once it succeeded: warnings, the fit's error curve, the
// held-out photo | render | difference panels, downloads and the viewer.
import { call, fetchArtifact, watchEvents, type JobEvent } from '../api';
import { h, clear, bytes, percent } from '../dom';

interface Artifact {
  name: string;
  sizeBytes?: string;
  mediaType?: string;
}

const LOG_TAIL = 30;

export function showJob(main: HTMLElement, jobId: string): () => void {
  const title = h('h1', {}, `Job ${jobId}`);
  const state = h('span', { class: 'state', 'data-testid': 'job-state' }, '');
  const bar = h('progress', { max: 1, value: 0, 'data-testid': 'job-progress' });
  const barLabel = h('span', { 'data-testid': 'job-percent' }, '0%');
  const stage = h('p', { 'data-testid': 'job-stage' });
  const actions = h('p');
  const log = h('pre', { class: 'log', 'data-testid': 'job-log' });
  const events = h('ol', { class: 'events', 'data-testid': 'job-events' });
  const result = h('section', { 'data-testid': 'job-result' });
  const message = h('p', { class: 'error', role: 'alert' });
  main.append(
    title,
    h('div', { class: 'card' }, h('p', {}, 'State: ', state), h('p', {}, bar, ' ', barLabel),
      stage, actions),
    message,
    h('h2', {}, 'Log'),
    log,
    result,
    h('details', {}, h('summary', {}, 'All events'), events),
  );

  let fraction = 0;
  const logLines: string[] = [];
  const setState = (s: string, reason?: string) => {
    state.textContent = s + (reason && s !== 'SUCCEEDED' ? `: ${reason}` : '');
    state.className = `state ${s}`;
    clear(actions,
      (s === 'QUEUED' || s === 'RUNNING' || s === 'UPLOADING') &&
        h('button', { onclick: () => act('cancel'), 'data-testid': 'cancel' }, 'Cancel'),
      (s === 'FAILED' || s === 'CANCELLED') &&
        h('button', { onclick: () => act('retry'), 'data-testid': 'retry' }, 'Retry'));
    if (s === 'SUCCEEDED') {
      fraction = 1;
      showProgress();
    }
  };
  const act = async (verb: string) => {
    try {
      await call('POST', `/v1/jobs/${jobId}:${verb}`);
    } catch (error) {
      message.textContent = String(error);
    }
  };
  const showProgress = () => {
    bar.value = fraction;
    barLabel.textContent = percent(fraction);
  };
  const onEvent = (event: JobEvent) => {
    events.append(h('li', { 'data-seq': event.seq }, describe(event)));
    if (event.stateChange?.to) {
      setState(event.stateChange.to, event.stateChange.reason);
      if (event.stateChange.to === 'SUCCEEDED') showResult(jobId, result);
    }
    if (event.progress) {
      fraction = Math.max(fraction, event.progress.jobFraction ?? 0);
      showProgress();
      stage.textContent = `${event.progress.stage ?? ''}: ${event.progress.message ?? ''} ` +
        `(${percent(event.progress.fraction ?? 0)} of the stage)`;
    }
    if (event.log) {
      logLines.push(event.log);
      log.textContent = logLines.slice(-LOG_TAIL).join('\n');
    }
  };
  let stream: { stop(): void } | null = null;
  call<{ job: { name?: string; state?: string; failureReason?: string } }>('GET', `/v1/jobs/${jobId}`)
    .then(({ job }) => {
      title.textContent = job.name ? `${job.name} (job ${jobId})` : `Job ${jobId}`;
      setState(job.state ?? '', job.failureReason);
      stream = watchEvents(jobId, 0, onEvent, (m) => (message.textContent = m));
    })
    .catch((error) => (message.textContent = String(error)));
  return () => stream?.stop();
}

function describe(event: JobEvent): string {
  const time = new Date(Number(event.timeUnixMs)).toLocaleTimeString();
  if (event.stateChange) {
    return `${time} ${event.stateChange.from ?? ''} -> ${event.stateChange.to}` +
      (event.stateChange.reason ? `: ${event.stateChange.reason}` : '');
  }
  if (event.progress) {
    return `${time} ${event.progress.stage} ${percent(event.progress.fraction ?? 0)} ${event.progress.message ?? ''}`;
  }
  if (event.artifact) return `${time} artifact ${event.artifact.name}`;
  if (event.photo) return `${time} photo ${event.photo.name} ${event.photo.verdict ? (event.photo.verdict.accepted ? 'accepted' : 'rejected') : 'deleted'}`;
  if (event.coverage) return `${time} coverage ${event.coverage.registered ?? 0}/${event.coverage.photos ?? 0}`;
  return `${time} ${event.log ?? ''}`;
}

// The result of a SUCCEEDED job: warnings, the error curve, held-out panels, downloads.
async function showResult(jobId: string, section: HTMLElement): Promise<void> {
  clear(section, h('h2', {}, 'Result'),
    h('p', {}, h('a', { href: `#/view/${jobId}`, class: 'button', 'data-testid': 'open-viewer' }, 'Open the viewer'),
      ' ', h('a', { href: `glb_preview.html#${jobId}`, 'data-testid': 'open-glb' }, 'glTF preview (model-viewer)')));
  const listing = await call<{ artifacts?: Artifact[] }>('GET', `/v1/jobs/${jobId}/artifacts`);
  const artifacts = listing.artifacts ?? [];
  const report = artifacts.find((a) => a.name === 'report.json')
    ? await (await fetchArtifact(jobId, 'report.json')).json()
    : null;
  if (report?.warnings?.length) {
    section.append(h('h3', {}, 'Warnings'),
      h('ul', { 'data-testid': 'warnings' }, ...report.warnings.map((w: string) => h('li', {}, w))));
  }
  const iterations = report?.svbrdf?.iterations ?? [];
  if (iterations.length) section.append(h('h3', {}, 'The fit'), errorCurve(iterations));
  const panels = artifacts.filter((a) => /^result\/renders\/heldout_.*\.png$/.test(a.name));
  if (panels.length) {
    const gallery = h('div', { class: 'gallery', 'data-testid': 'heldout' });
    section.append(h('h3', {}, 'Held-out photos: photo | render | difference'), gallery);
    for (const panel of panels) {
      const blob = await (await fetchArtifact(jobId, panel.name)).blob();
      gallery.append(h('figure', {}, h('img', { src: URL.createObjectURL(blob), alt: panel.name }),
        h('figcaption', {}, panel.name.replace(/^.*heldout_/, ''))));
    }
  }
  section.append(h('h3', {}, 'Downloads'), h('ul', { class: 'downloads', 'data-testid': 'downloads' },
    ...artifacts.map((a) => h('li', {}, h('a', {
      href: '#', onclick: (e: Event) => {
        e.preventDefault();
        download(jobId, a.name);
      },
    }, a.name), ` ${bytes(Number(a.sizeBytes ?? 0))}`))));
}

// Downloads need the token, so they go through fetch and a blob URL.
async function download(jobId: string, name: string): Promise<void> {
  const blob = await (await fetchArtifact(jobId, name)).blob();
  const link = h('a', { href: URL.createObjectURL(blob), download: name.replace(/\//g, '_') });
  link.click();
  setTimeout(() => URL.revokeObjectURL(link.href), 10000);
}

// Training and held-out RMSE per iteration of the alternating fit (report.json's
// svbrdf.iterations); the kept iteration is the lowest held-out error.
function errorCurve(iterations: { iteration: number; train_rmse: number; test_rmse: number }[]): SVGElement {
  const ns = 'http://www.w3.org/2000/svg';
  const width = 480, height = 200, pad = 36;
  const svg = document.createElementNS(ns, 'svg');
  svg.setAttribute('viewBox', `0 0 ${width} ${height}`);
  svg.setAttribute('class', 'curve');
  svg.setAttribute('data-testid', 'error-curve');
  const values = iterations.flatMap((i) => [i.train_rmse, i.test_rmse]);
  const lo = Math.min(...values), hi = Math.max(...values);
  const x = (k: number) => pad + ((width - 2 * pad) * k) / Math.max(1, iterations.length - 1);
  const y = (v: number) => height - pad - ((height - 2 * pad) * (v - lo)) / Math.max(1e-12, hi - lo);
  for (const [key, cls] of [['train_rmse', 'train'], ['test_rmse', 'test']] as const) {
    const line = document.createElementNS(ns, 'polyline');
    line.setAttribute('points', iterations.map((it, k) => `${x(k).toFixed(1)},${y(it[key]).toFixed(1)}`).join(' '));
    line.setAttribute('class', cls);
    svg.append(line);
  }
  const text = (tx: number, ty: number, s: string, cls = '') => {
    const t = document.createElementNS(ns, 'text');
    t.setAttribute('x', String(tx));
    t.setAttribute('y', String(ty));
    if (cls) t.setAttribute('class', cls);
    t.textContent = s;
    svg.append(t);
  };
  text(pad, 14, `RMSE ${hi.toFixed(4)}`);
  text(pad, height - 8, `${lo.toFixed(4)} · iterations 1-${iterations.length}`);
  text(width - pad - 110, 14, 'training', 'train');
  text(width - pad - 50, 14, 'held-out', 'test');
  return svg;
}
