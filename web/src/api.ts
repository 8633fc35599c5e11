// The browser's client of svbrdf-server's HTTP/JSON API (server/README.md, "HTTP API"): the
// token, JSON calls with the server's error messages, tus uploads, and job events as a resumable
// Server-Sent Events stream (read with fetch, because EventSource cannot send the token).
import * as tus from 'tus-js-client';

const TOKEN_KEY = 'svbrdf.token';

export class ApiError extends Error {
  constructor(
    readonly status: number,
    message: string,
  ) {
    super(message);
  }
}

export function savedToken(): string | null {
  return localStorage.getItem(TOKEN_KEY);
}
export function saveToken(token: string | null): void {
  if (token) localStorage.setItem(TOKEN_KEY, token);
  else localStorage.removeItem(TOKEN_KEY);
}

function auth(): Record<string, string> {
  const token = savedToken();
  return token ? { Authorization: `Bearer ${token}` } : {};
}

// What to tell the person for an error reply: the server's own message, or the status.
async function errorOf(reply: Response): Promise<ApiError> {
  let message = `${reply.status} ${reply.statusText}`;
  try {
    const body = await reply.json();
    if (body?.error?.message) message = body.error.message;
  } catch {
    // not JSON: keep the status line
  }
  if (reply.status === 401) {
    message = `the server does not accept this token (${message}); sign in with a valid one`;
  }
  return new ApiError(reply.status, message);
}

export async function call<T = any>(method: string, route: string, body?: unknown): Promise<T> {
  const reply = await fetch(route, {
    method,
    headers: { ...auth(), 'Content-Type': 'application/json' },
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  if (!reply.ok) throw await errorOf(reply);
  const text = await reply.text();
  return (text ? JSON.parse(text) : {}) as T;
}

export async function fetchArtifact(jobId: string, name: string): Promise<Response> {
  const reply = await fetch(artifactUrl(jobId, name), { headers: auth() });
  if (!reply.ok) throw await errorOf(reply);
  return reply;
}
export function artifactUrl(jobId: string, name: string): string {
  return `/v1/jobs/${jobId}/artifacts/${name.split('/').map(encodeURIComponent).join('/')}`;
}

async function sha256Hex(file: Blob): Promise<string> {
  const digest = await crypto.subtle.digest('SHA-256', await file.arrayBuffer());
  return Array.from(new Uint8Array(digest), (b) => b.toString(16).padStart(2, '0')).join('');
}

export interface UploadCallbacks {
  onProgress(sent: number, total: number): void;
  onRetry(error: string): void;
}

// One photo into an open job with tus: resumes from the server's offset after a dropped
// connection (tus-js-client retries with backoff, then HEADs the offset); resolves with the
// upload's URL (its DELETE is the retake).
export async function uploadPhoto(
  jobId: string,
  file: File,
  callbacks: UploadCallbacks,
): Promise<string> {
  const sha256 = await sha256Hex(file);
  return new Promise((resolve, reject) => {
    const upload = new tus.Upload(file, {
      endpoint: `/v1/jobs/${jobId}/uploads`,
      headers: auth(),
      metadata: { filename: file.name, sha256 },
      chunkSize: 1 << 20,
      retryDelays: [500, 1000, 2000, 4000, 8000],
      removeFingerprintOnSuccess: true,
      onProgress: callbacks.onProgress,
      onShouldRetry: (error) => {
        const status = (error as tus.DetailedError).originalResponse?.getStatus() ?? 0;
        const retry = status === 0 || status === 409 || status === 423 || status >= 500;
        if (retry) callbacks.onRetry(String(error.message || error));
        return retry;
      },
      onError: (error) => reject(new Error(`upload of ${file.name} failed: ${error.message}`)),
      onSuccess: () => resolve(upload.url ?? ''),
    });
    upload.start();
  });
}

export interface JobEvent {
  jobId: string;
  seq: string;
  timeUnixMs: string;
  stateChange?: { from?: string; to?: string; attempt?: number; reason?: string };
  progress?: {
    stage?: string;
    fraction?: number;
    jobFraction?: number;
    message?: string;
    metrics?: Record<string, number>;
  };
  artifact?: { name: string; mediaType?: string; sizeBytes?: string };
  log?: string;
  photo?: { name: string; verdict?: Verdict };
  coverage?: Coverage;
}
export interface Verdict {
  accepted?: boolean;
  reason?: string;
  warnings?: string[];
  width?: number;
  height?: number;
}
export interface Coverage {
  photos?: number;
  registered?: number;
  unregistered?: string[];
  gaps?: { fromDeg?: number; toDeg?: number; after?: string; before?: string; side?: string }[];
  elevationMinDeg?: number;
  elevationMaxDeg?: number;
  thetaHP5Deg?: number;
  thetaHMedianDeg?: number;
  thetaHP95Deg?: number;
  highlightFraction?: number;
  advice?: string[];
  note?: string;
}

const TERMINAL = ['SUCCEEDED', 'FAILED', 'CANCELLED'];
export const isTerminal = (state?: string) => !!state && TERMINAL.includes(state);

// Streams the job's events with seq > afterSeq to onEvent, in order, each once: reconnects after
// a dropped stream with Last-Event-ID = the last seq delivered. Ends when the server ends the
// stream at a terminal state (204 on a reconnect) or when stop() is called.
export function watchEvents(
  jobId: string,
  afterSeq: number,
  onEvent: (event: JobEvent) => void,
  onError: (message: string) => void,
): { stop(): void; done: Promise<void> } {
  const controller = new AbortController();
  let last = afterSeq;
  const done = (async () => {
    for (let attempt = 0; !controller.signal.aborted; attempt++) {
      try {
        const reply = await fetch(`/v1/jobs/${jobId}/events`, {
          headers: { ...auth(), Accept: 'text/event-stream', 'Last-Event-ID': String(last) },
          signal: controller.signal,
        });
        if (reply.status === 204) return;
        if (!reply.ok) throw await errorOf(reply);
        attempt = 0;
        const reader = reply.body!.pipeThrough(new TextDecoderStream()).getReader();
        let buffer = '';
        for (;;) {
          const { value, done: ended } = await reader.read();
          if (ended) break;
          buffer += value;
          let end;
          while ((end = buffer.indexOf('\n\n')) >= 0) {
            const frame = buffer.slice(0, end);
            buffer = buffer.slice(end + 2);
            const data = frame.split('\n').find((line) => line.startsWith('data: '));
            if (!data) continue;
            const event = JSON.parse(data.slice(6)) as JobEvent;
            if (Number(event.seq) <= last) continue;  // never twice
            last = Number(event.seq);
            onEvent(event);
          }
        }
      } catch (error) {
        if (controller.signal.aborted) return;
        if (error instanceof ApiError && error.status < 500) {
          onError(error.message);
          return;
        }
        onError(`event stream interrupted (${error}); reconnecting`);
      }
      await new Promise((r) => setTimeout(r, Math.min(8000, 500 * 2 ** attempt)));
    }
  })();
  return { stop: () => controller.abort(), done };
}
