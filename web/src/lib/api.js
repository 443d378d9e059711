// A small client of the JSON API (docs/api.md): same-origin fetch with the
// session cookie, the CSRF token on state-changing requests, and errors
// turned into ApiError {status, code, message, field}.

export class ApiError extends Error {
  constructor(status, code, message, field) {
    super(message || code || `HTTP ${status}`);
    this.name = 'ApiError';
    this.status = status;
    this.code = code;
    this.field = field;
  }
}

let csrfToken = '';
export function setCsrf(token) {
  csrfToken = token || '';
}
export function csrf() {
  return csrfToken;
}

export async function api(method, path, body) {
  const headers = {};
  const init = { method, headers, credentials: 'same-origin' };
  if (method !== 'GET' && method !== 'HEAD') {
    headers['X-CSRF-Token'] = csrfToken;
    headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body ?? {});
  }
  let res;
  try {
    res = await fetch(path, init);
  } catch (e) {
    throw new ApiError(0, 'network', 'the server cannot be reached');
  }
  if (res.status === 204) return {};
  const type = res.headers.get('content-type') || '';
  if (!type.includes('json')) {
    if (!res.ok) throw new ApiError(res.status, 'http', `HTTP ${res.status}`);
    return res;
  }
  const j = await res.json().catch(() => ({}));
  if (!res.ok) {
    const e = j.error || {};
    const err = new ApiError(res.status, e.code, e.message, e.field);
    err.body = j;
    throw err;
  }
  if (j.csrf_token) setCsrf(j.csrf_token);
  return j;
}

export const get = (p) => api('GET', p);
export const post = (p, b) => api('POST', p, b);
export const patch = (p, b) => api('PATCH', p, b);
export const del = (p) => api('DELETE', p);

export async function getBinary(path) {
  const res = await fetch(path, { credentials: 'same-origin' });
  if (!res.ok) throw new ApiError(res.status, 'http', `HTTP ${res.status}`);
  return res.arrayBuffer();
}
