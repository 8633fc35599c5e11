// My jobs, newest first, with state and overall progress; refreshed every few seconds while any
// job is still moving.
import { call, isTerminal } from '../api';
import { h, clear, percent } from '../dom';

interface Job {
  jobId: string;
  name?: string;
  state?: string;
  photoCount?: number;
  createTimeUnixMs?: string;
  failureReason?: string;
  progress?: { stage?: string; jobFraction?: number };
}

export function showJobs(main: HTMLElement): () => void {
  const table = h('tbody');
  const status = h('p', { class: 'hint' });
  main.append(
    h('h1', {}, 'My jobs'),
    h('p', {}, h('a', { href: '#/new', class: 'button' }, 'New capture')),
    h(
      'table',
      { class: 'jobs', 'data-testid': 'jobs' },
      h('thead', {}, h('tr', {}, h('th', {}, 'Job'), h('th', {}, 'State'), h('th', {}, 'Photos'),
        h('th', {}, 'Progress'), h('th', {}, 'Created'))),
      table,
    ),
    status,
  );
  let timer = 0;
  const refresh = async () => {
    try {
      const page = await call<{ jobs?: Job[] }>('GET', '/v1/jobs?pageSize=100');
      const jobs = page.jobs ?? [];
      clear(table, ...jobs.map(row));
      status.textContent = jobs.length ? '' : 'No jobs yet: start a new capture.';
      if (jobs.some((j) => !isTerminal(j.state))) timer = window.setTimeout(refresh, 3000);
    } catch (error) {
      status.textContent = String(error);
    }
  };
  refresh();
  return () => window.clearTimeout(timer);
}

function row(job: Job): HTMLElement {
  const fraction = job.state === 'SUCCEEDED' ? 1 : job.progress?.jobFraction ?? 0;
  return h(
    'tr',
    { 'data-job': job.jobId },
    h('td', {}, h('a', { href: `#/job/${job.jobId}` }, job.name || `job ${job.jobId}`)),
    h('td', { class: `state ${job.state}`, title: job.failureReason ?? '' }, job.state ?? ''),
    h('td', {}, String(job.photoCount ?? 0)),
    h('td', {}, h('progress', { max: 1, value: fraction }), ` ${percent(fraction)}`,
      job.progress?.stage && !isTerminal(job.state) ? ` ${job.progress.stage}` : ''),
    h('td', {}, job.createTimeUnixMs ? new Date(Number(job.createTimeUnixMs)).toLocaleString() : ''),
  );
}
