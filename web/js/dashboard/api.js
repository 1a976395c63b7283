/**
 * The researcher API client (docs/http-api.md, "Researcher"): the token goes in the Authorization header
 * only, never in a URL. No DOM, no storage (main.js keeps the token in sessionStorage).
 * @module dashboard/api
 */

/** An HTTP error with the server's one-sentence `detail` (status 0: the network failed). */
export class AdminError extends Error {
  /**
   * @param {number} status
   * @param {string} detail
   */
  constructor(status, detail) {
    super(detail);
    this.name = 'AdminError';
    this.status = status;
    this.detail = detail;
  }
}

/**
 * @typedef {{id: string, title: string, is_open: boolean, sessions: number, ratings: number, created_at: string}} Study
 * @typedef {{stimulus_id: number, model: string, variant: string, is_reference: boolean, votes: number,
 *            assigned: number, target?: number}} StimulusProgress
 * @typedef {{study_id: string, sessions: {started: number, finished: number, abandoned: number, active: number},
 *            last_seen: (string|null), ratings: number, stimuli: StimulusProgress[], target_votes?: number}} Progress
 * @typedef {{results: object|null, status: number, detail: string}} ResultsAnswer
 */

/**
 * @param {*} body
 * @param {number} status
 * @returns {string}
 */
function detailOf(body, status) {
  const d = body && body.detail;
  if (typeof d === 'string') return d;
  if (Array.isArray(d)) return d.map((e) => `${(e.loc || []).join('.')}: ${e.msg}`).join('; ');
  return `the server answered HTTP ${status}`;
}

/**
 * A file name from a Content-Disposition header, reduced to safe characters (or null).
 * @param {string|null} header
 * @returns {string|null}
 */
export function filenameFromDisposition(header) {
  if (!header) return null;
  const m = /filename\*?=(?:UTF-8'')?"?([^";]+)"?/i.exec(header);
  if (!m) return null;
  let name = m[1];
  try { name = decodeURIComponent(name); } catch { /* keep as is */ }
  name = name.replace(/[^A-Za-z0-9._-]+/g, '_').replace(/^[._]+/, '');
  return name || null;
}

export class AdminClient {
  /**
   * @param {object} [options]
   * @param {typeof fetch} [options.fetch]
   * @param {number} [options.timeoutMs] per request (default 60 s: results may take a while)
   */
  constructor(options = {}) {
    this.fetch = options.fetch ?? ((...a) => globalThis.fetch(...a));
    this.timeoutMs = options.timeoutMs ?? 60000;
    /** @type {string|null} */
    this.token = null;
  }

  /** @param {string|null} token */
  setToken(token) { this.token = token; }

  /**
   * @param {string} method
   * @param {string} path
   * @param {*} [body]
   * @param {string} [accept]
   * @returns {Promise<Response>} any HTTP answer; AdminError(0) on a network failure or timeout
   */
  async send(method, path, body, accept = 'application/json') {
    /** @type {Record<string, string>} */
    const headers = { Accept: accept };
    if (body !== undefined) headers['Content-Type'] = 'application/json';
    if (this.token) headers.Authorization = `Bearer ${this.token}`;
    const controller = new AbortController();
    const timer = setTimeout(() => controller.abort(), this.timeoutMs);
    try {
      return await this.fetch(path, {
        method, headers, body: body === undefined ? undefined : JSON.stringify(body),
        signal: controller.signal, cache: 'no-store', credentials: 'omit', referrerPolicy: 'no-referrer',
      });
    } catch (e) {
      throw new AdminError(0, controller.signal.aborted ? 'the server did not answer in time'
        : 'the server cannot be reached (network error)');
    } finally {
      clearTimeout(timer);
    }
  }

  /**
   * JSON request; non-2xx answers throw AdminError with the server's detail.
   * @param {string} method
   * @param {string} path
   * @param {*} [body]
   * @returns {Promise<*>}
   */
  async json(method, path, body) {
    const res = await this.send(method, path, body);
    let data = null;
    try { data = await res.json(); } catch { data = null; }
    if (!res.ok) throw new AdminError(res.status, detailOf(data, res.status));
    return data;
  }

  /** @returns {Promise<Study[]>} */
  studies() { return this.json('GET', '/api/admin/studies'); }

  /**
   * @param {string} id
   * @param {boolean} isOpen
   * @returns {Promise<Study>}
   */
  setOpen(id, isOpen) { return this.json('PATCH', `/api/admin/studies/${encodeURIComponent(id)}`, { is_open: isOpen }); }

  /** @param {string} id @returns {Promise<Progress>} */
  progress(id) { return this.json('GET', `/api/admin/studies/${encodeURIComponent(id)}/progress`); }

  /** @param {string} id @returns {Promise<object[]>} */
  sessions(id) { return this.json('GET', `/api/admin/studies/${encodeURIComponent(id)}/sessions`); }

  /**
   * @param {string} id
   * @param {{screening: string, zscore: boolean}} options
   * @returns {Promise<object>}
   */
  results(id, options) {
    return this.json('GET', `/api/admin/studies/${encodeURIComponent(id)}/results?${resultsQuery(options)}`);
  }

  /**
   * Fetch a file with the token and return it as a Blob with a file name.
   * @param {string} path
   * @param {string} fallbackName used when the answer names no file
   * @returns {Promise<{blob: Blob, filename: string}>}
   */
  async file(path, fallbackName) {
    const res = await this.send('GET', path, undefined, '*/*');
    if (!res.ok) {
      let data = null;
      try { data = await res.json(); } catch { data = null; }
      throw new AdminError(res.status, detailOf(data, res.status));
    }
    const blob = await res.blob();
    return { blob, filename: filenameFromDisposition(res.headers.get('Content-Disposition')) ?? fallbackName };
  }
}

/**
 * @param {{screening: string, zscore: boolean}} options
 * @returns {string}
 */
export function resultsQuery(options) {
  return new URLSearchParams({ screening: options.screening, zscore: String(Boolean(options.zscore)) }).toString();
}
