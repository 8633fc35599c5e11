// What the HTTP API tests' node scripts share: failing with a reason, JSON calls and one tus
// upload with tus-js-client.
'use strict';
const crypto = require('crypto');
const tus = require('tus-js-client');

function fail(message) {
  console.error(`FAIL: ${message}`);
  process.exit(1);
}

function sha256Hex(bytes) {
  return crypto.createHash('sha256').update(bytes).digest('hex');
}

// A client of the server at `base` with `token`.
function client(base, token) {
  const auth = { Authorization: `Bearer ${token}` };
  // A JSON call; fails the script on an error status.
  async function api(method, route, body) {
    const reply = await fetch(base + route, {
      method,
      headers: { ...auth, 'Content-Type': 'application/json' },
      body: body === undefined ? undefined : JSON.stringify(body),
    });
    const text = await reply.text();
    if (!reply.ok) fail(`${method} ${route}: ${reply.status} ${text}`);
    return text ? JSON.parse(text) : {};
  }
  // One tus upload; resolves with the upload URL when done, or once `cutAt` (a fraction) of the
  // bytes are in, when it is aborted there (tus-js-client's abort: the server keeps them).
  function upload(jobId, name, bytes, extra = {}, cutAt = 0) {
    return new Promise((resolve, reject) => {
      const u = new tus.Upload(bytes, {
        endpoint: `${base}/v1/jobs/${jobId}/uploads`,
        headers: auth,
        metadata: { filename: name, sha256: sha256Hex(bytes) },
        retryDelays: [],
        onError: reject,
        onSuccess: () => resolve(u.url),
        onChunkComplete: (chunk, sent, total) => {
          if (cutAt > 0 && sent >= cutAt * total) u.abort(false).then(() => resolve(u.url));
        },
        ...extra,
      });
      u.start();
    });
  }
  return { auth, api, upload };
}

module.exports = { fail, sha256Hex, client };
