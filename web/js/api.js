// REST helper: one place that turns a non-2xx answer into an Error carrying the server's detail text,
// so every caller can show it in the message line (docs/api.md: errors are {"detail": "..."}).

export class ApiError extends Error {
  constructor(status, detail) {
    super(detail);
    this.status = status;
  }
}

function detailText(status, data, statusText) {
  if (data && data.detail !== undefined) {
    const d = data.detail;
    if (typeof d === 'string') return d;
    // FastAPI's default 422: a list of {loc, msg}; name the field.
    if (Array.isArray(d)) return d.map((e) => `${(e.loc || []).join('.')}: ${e.msg}`).join('; ');
    return JSON.stringify(d);
  }
  return `${status} ${statusText}`.trim();
}

export async function api(method, path, body) {
  const opts = { method, headers: {}, credentials: 'same-origin' };
  if (body !== undefined) {
    opts.headers['Content-Type'] = 'application/json';
    opts.body = JSON.stringify(body);
  }
  const res = await fetch(path, opts);
  const text = await res.text();
  let data = null;
  if (text) {
    try { data = JSON.parse(text); } catch { data = text; }
  }
  if (!res.ok) throw new ApiError(res.status, detailText(res.status, data, res.statusText));
  return data;
}

const messageEl = () => document.getElementById('message');
let clearTimer = null;

/** Show a line in the message bar: kind 'error' stays 10 s, 'info' 5 s. */
export function showMessage(text, kind = 'error') {
  const el = messageEl();
  el.textContent = text;
  el.className = `message ${kind}`;
  clearTimeout(clearTimer);
  clearTimer = setTimeout(() => { el.textContent = ''; el.className = 'message'; }, kind === 'error' ? 10000 : 5000);
}

/** Run an API call and report its failure (the server's detail) in the message line. */
export async function tryApi(method, path, body, okText) {
  try {
    const data = await api(method, path, body);
    if (okText) showMessage(okText, 'info');
    return data;
  } catch (err) {
    showMessage(err instanceof ApiError ? `${err.message} (${err.status})` : `request failed: ${err.message}`);
    return undefined;
  }
}
