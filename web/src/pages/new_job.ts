// A new capture: photos dropped (or picked, a folder too) go into an open job one by one with
// tus (per-file progress; a dropped connection resumes at the server's offset), each gets the
// server's verdict as it arrives, the coverage summary says what the photos still miss, and
// "Submit" commits the job.
import { call, uploadPhoto, watchEvents, type Coverage, type JobEvent, type Verdict } from '../api';
import { h, clear, bytes } from '../dom';

interface Row {
  file: File;
  element: HTMLElement;
  bar: HTMLProgressElement;
  status: HTMLElement;
  state: 'queued' | 'uploading' | 'checking' | 'accepted' | 'rejected' | 'failed' | 'removed';
}

export function showNewJob(main: HTMLElement): () => void {
  const name = h('input', {
    id: 'job-name',
    value: `capture ${new Date().toISOString().slice(0, 16).replace('T', ' ')}`,
    'data-testid': 'job-name',
  });
  const overrides = h('textarea', {
    id: 'overrides',
    rows: 3,
    placeholder: '{"pipeline": {"stop_after": "mvs"}}',
    'data-testid': 'overrides',
  });
  const picker = h('input', { type: 'file', multiple: true, accept: 'image/*,.heic,.tif,.tiff,.exr',
    'data-testid': 'file-input' });
  const folder = h('input', { type: 'file', webkitdirectory: true, 'data-testid': 'folder-input' });
  const drop = h('div', { class: 'drop', 'data-testid': 'drop-zone' },
    'Drop photos or a folder here, or pick them: ', picker, ' folder: ', folder);
  const rows = h('tbody');
  const coverage = h('section', { class: 'coverage', 'data-testid': 'coverage' },
    h('p', { class: 'hint' }, 'What the photos cover appears here once a few have arrived.'));
  const message = h('p', { class: 'error', role: 'alert', 'data-testid': 'new-job-error' });
  const submit = h('button', { disabled: true, 'data-testid': 'submit' }, 'Submit');
  main.append(
    h('h1', {}, 'New capture'),
    h('div', { class: 'card' }, h('label', { for: 'job-name' }, 'Name'), name,
      h('details', {}, h('summary', {}, 'Pipeline options (JSON overrides)'), overrides)),
    drop,
    h('table', { class: 'photos' }, h('thead', {}, h('tr', {}, h('th', {}, 'Photo'),
      h('th', {}, 'Size'), h('th', {}, 'Upload'), h('th', {}, 'Verdict'))), rows),
    coverage,
    h('p', {}, submit),
    message,
  );

  let jobId: Promise<string> | null = null;
  let stream: { stop(): void } | null = null;
  const byName = new Map<string, Row>();
  const queue: Row[] = [];
  let uploading = false;

  const updateSubmit = () => {
    const all = [...byName.values()];
    submit.disabled =
      !all.some((r) => r.state === 'accepted') ||
      all.some((r) => ['queued', 'uploading', 'checking'].includes(r.state));
  };
  const onEvent = (event: JobEvent) => {
    if (event.photo) {
      const row = byName.get(event.photo.name);
      if (row && event.photo.verdict) showVerdict(row, event.photo.verdict, remove);
    }
    if (event.coverage) clear(coverage, ...coverageView(event.coverage));
    updateSubmit();
  };
  const openJob = (): Promise<string> => {
    if (!jobId) {
      let body: Record<string, unknown> = { name: name.value, requestId: crypto.randomUUID() };
      if (overrides.value.trim()) {
        body = { ...body, options: { overridesJson: overrides.value.trim() } };
      }
      jobId = call<{ jobId: string }>('POST', '/v1/jobs', body).then((job) => {
        stream = watchEvents(job.jobId, 0, onEvent, (m) => (message.textContent = m));
        name.disabled = overrides.disabled = true;
        return job.jobId;
      });
      jobId.catch((error) => {
        message.textContent = `Cannot create the job: ${error.message}`;
        jobId = null;
      });
    }
    return jobId;
  };
  const remove = async (row: Row) => {
    const id = await openJob();
    await call('DELETE', `/v1/jobs/${id}/photos/${encodeURIComponent(row.file.name)}`);
    row.state = 'removed';
    row.element.remove();
    byName.delete(row.file.name);
    updateSubmit();
  };
  const pump = async () => {
    if (uploading) return;
    uploading = true;
    for (let row = queue.shift(); row; row = queue.shift()) {
      try {
        const id = await openJob();
        row.state = 'uploading';
        row.element.dataset.state = row.state;
        await uploadPhoto(id, row.file, {
          onProgress: (sent, total) => (row.bar.value = total ? sent / total : 1),
          onRetry: (error) => (row.status.textContent = `connection lost, resuming (${error})`),
        });
        if (row.state === 'uploading') {
          row.state = 'checking';
          row.element.dataset.state = row.state;
          row.status.textContent = 'checking...';
        }
      } catch (error) {
        row.state = 'failed';
        row.element.dataset.state = row.state;
        row.status.textContent = String(error);
      }
      updateSubmit();
    }
    uploading = false;
  };
  const add = (files: Iterable<File>) => {
    message.textContent = '';
    for (const file of files) {
      if (file.name.startsWith('.')) continue;
      const old = byName.get(file.name);
      if (old && old.state !== 'rejected' && old.state !== 'failed') continue;  // same shot twice
      if (old) old.element.remove();  // a retake under the same name replaces the photo
      const bar = h('progress', { max: 1, value: 0 });
      const status = h('span', { class: 'verdict' }, 'queued');
      const element = h('tr', { 'data-testid': 'photo-row', 'data-name': file.name, 'data-state': 'queued' },
        h('td', {}, file.name), h('td', {}, bytes(file.size)), h('td', {}, bar), h('td', {}, status));
      const row: Row = { file, element, bar, status, state: 'queued' };
      byName.set(file.name, row);
      rows.append(element);
      queue.push(row);
    }
    updateSubmit();
    pump();
  };
  picker.addEventListener('change', () => add(picker.files ?? []));
  folder.addEventListener('change', () => add(folder.files ?? []));
  drop.addEventListener('dragover', (e) => {
    e.preventDefault();
    drop.classList.add('over');
  });
  drop.addEventListener('dragleave', () => drop.classList.remove('over'));
  drop.addEventListener('drop', async (e) => {
    e.preventDefault();
    drop.classList.remove('over');
    add(await droppedFiles(e.dataTransfer));
  });
  submit.addEventListener('click', async () => {
    submit.disabled = true;
    try {
      const id = await openJob();
      await call('POST', `/v1/jobs/${id}:commit`);
      location.hash = `#/job/${id}`;
    } catch (error) {
      message.textContent = `Cannot submit: ${error}`;
      updateSubmit();
    }
  });
  return () => stream?.stop();
}

function showVerdict(row: Row, verdict: Verdict, remove: (row: Row) => void): void {
  row.bar.value = 1;
  row.state = verdict.accepted ? 'accepted' : 'rejected';
  row.element.dataset.state = row.state;
  const warnings = verdict.warnings ?? [];
  clear(
    row.status,
    verdict.accepted ? '✓ accepted' : `✗ ${verdict.reason ?? 'rejected'}`,
    ...warnings.map((w) => h('div', { class: 'warning' }, `⚠ ${w}`)),
    !verdict.accepted &&
      h('button', { class: 'small', onclick: () => remove(row), 'data-testid': 'remove' },
        'Remove (then drop the retake)'),
  );
}

function coverageView(c: Coverage): Node[] {
  const out: Node[] = [h('h2', {}, 'Coverage so far')];
  out.push(h('p', { 'data-testid': 'coverage-registered' },
    `${c.registered ?? 0} of ${c.photos ?? 0} photos register together.`));
  if (c.note) out.push(h('p', { class: 'hint' }, c.note));
  if ((c.registered ?? 0) >= 3) {
    out.push(h('p', {}, `Elevation ${Math.round(c.elevationMinDeg ?? 0)}° to ` +
      `${Math.round(c.elevationMaxDeg ?? 0)}°; highlights seen on ` +
      `${Math.round(100 * (c.highlightFraction ?? 0))}% of the surface ` +
      `(theta_h ${Math.round(c.thetaHP5Deg ?? 0)}-${Math.round(c.thetaHP95Deg ?? 0)}°).`));
    out.push(compass(c));
  }
  const advice = c.advice ?? [];
  if (advice.length) {
    out.push(h('ul', { class: 'advice', 'data-testid': 'coverage-advice' }, ...advice.map((a) => h('li', {}, a))));
  } else if ((c.registered ?? 0) >= 3) {
    out.push(h('p', { class: 'ok', 'data-testid': 'coverage-advice' },
      'Nothing missing: all around, from above, with highlights.'));
  }
  return out;
}

// The directions around the object seen from above: covered arcs green, gaps red; 0° is the
// first shot, angles grow to the photographer's right (clockwise on the drawing).
function compass(c: Coverage): SVGElement {
  const ns = 'http://www.w3.org/2000/svg';
  const svg = document.createElementNS(ns, 'svg');
  svg.setAttribute('viewBox', '-60 -60 120 120');
  svg.setAttribute('class', 'compass');
  const arc = (from: number, to: number, cls: string) => {
    const p = (deg: number) => {
      const a = ((deg - 90) * Math.PI) / 180;  // 0° at the top
      return `${(50 * Math.cos(a)).toFixed(2)} ${(50 * Math.sin(a)).toFixed(2)}`;
    };
    const path = document.createElementNS(ns, 'path');
    const large = to - from > 180 ? 1 : 0;
    path.setAttribute('d', `M ${p(from)} A 50 50 0 ${large} 1 ${p(to)}`);
    path.setAttribute('class', cls);
    svg.append(path);
  };
  const gaps = c.gaps ?? [];
  if (!gaps.length) {
    arc(0, 179.9, 'covered');
    arc(180, 359.9, 'covered');
  }
  // Covered between one gap's end and the next gap's start.
  const sorted = [...gaps].sort((a, b) => (a.fromDeg ?? 0) - (b.fromDeg ?? 0));
  sorted.forEach((gap, i) => {
    arc(gap.fromDeg ?? 0, gap.toDeg ?? 0, 'gap');
    const next = sorted[(i + 1) % sorted.length];
    let start = (gap.toDeg ?? 0) % 360;
    let end = next.fromDeg ?? 0;
    if (end <= start) end += 360;
    arc(start, end, 'covered');
  });
  const label = document.createElementNS(ns, 'text');
  label.setAttribute('y', '4');
  label.setAttribute('text-anchor', 'middle');
  label.textContent = 'object';
  svg.append(label);
  return svg;
}

// The files of a drop, folders walked (webkitGetAsEntry).
async function droppedFiles(data: DataTransfer | null): Promise<File[]> {
  if (!data) return [];
  const entries = [...data.items].map((item) => item.webkitGetAsEntry?.()).filter(Boolean);
  if (!entries.length) return [...data.files];
  const files: File[] = [];
  const walk = async (entry: FileSystemEntry): Promise<void> => {
    if (entry.isFile) {
      files.push(await new Promise<File>((resolve, reject) => (entry as FileSystemFileEntry).file(resolve, reject)));
    } else if (entry.isDirectory) {
      const reader = (entry as FileSystemDirectoryEntry).createReader();
      for (;;) {
        const batch = await new Promise<FileSystemEntry[]>((resolve, reject) => reader.readEntries(resolve, reject));
        if (!batch.length) break;
        for (const child of batch) await walk(child);
      }
    }
  };
  for (const entry of entries) await walk(entry!);
  return files.sort((a, b) => a.name.localeCompare(b.name));
}
