/**
 * The HTTP client of the participant page (docs/http-api.md). One job: turn calls into requests and
 * responses into values or ApiError; no DOM, no storage (the outbox keeps ratings, main.js the token).
 * @module api
 */

/** An HTTP error with the server's one-sentence `detail`. */
export class ApiError extends Error {
  /**
   * @param {number} status HTTP status, 0 for a network failure
   * @param {string} detail
   */
  constructor(status, detail) {
    super(detail);
    this.name = 'ApiError';
    this.status = status;
    this.detail = detail;
  }
}

/**
 * @typedef {{id: number, position: number, kind: 'practice'|'trial', model_id: string, stimulus_url: string,
 *            reference_url: (string|null), reference_side: 'left'|'right', rated: boolean}} Trial
 * @typedef {{stimulus_url: string, reference_url: (string|null), stated_score: number, caption: string}} Example
 * @typedef {{session_id: string, study_id: string, status: string, phase: string,
 *            progress: {rated: number, total: number}, training: Example[], trials: Trial[],
 *            next_trial_id: (number|null), completion_code: (string|null), redirect_url: (string|null)}} SessionState
 */

/**
 * Turn an error body into one readable sentence (FastAPI 422 bodies carry a list).
 * @param {*} body
 * @param {number} status
 * @returns {string}
 */
export function detailOf(body, status) {
  const d = body && body.detail;
  if (typeof d === 'string') return d;
  if (Array.isArray(d)) {
    return d.map((e) => `${(e.loc || []).join('.')}: ${e.msg}`).join('; ');
  }
  return `the server answered HTTP ${status}`;
}

export class ApiClient {
  /**
   * @param {object} [options]
   * @param {string} [options.base] URL prefix of the API (default: same origin)
   * @param {typeof fetch} [options.fetch]
   * @param {number} [options.timeoutMs] per request (default 15 s)
   */
  constructor(options = {}) {
    this.base = options.base ?? '';
    this.fetch = options.fetch ?? ((...a) => globalThis.fetch(...a));
    this.timeoutMs = options.timeoutMs ?? 15000;
    /** @type {string|null} */
    this.token = null;
  }

  /** @param {string|null} token the session's bearer token */
  setToken(token) { this.token = token; }

  /**
   * @param {string} method
   * @param {string} path
   * @param {*} [body]
   * @returns {Promise<{status: number, body: *}>} any HTTP answer; rejects only on a network failure
   */
  async raw(method, path, body) {
    /** @type {Record<string, string>} */
    const headers = { Accept: 'application/json' };
    if (body !== undefined) headers['Content-Type'] = 'application/json';
    if (this.token) headers.Authorization = `Bearer ${this.token}`;
    const controller = new AbortController();
    const timer = setTimeout(() => controller.abort(), this.timeoutMs);
    try {
      const res = await this.fetch(this.base + path, {
        method, headers, body: body === undefined ? undefined : JSON.stringify(body),
        signal: controller.signal, cache: 'no-store',
      });
      let parsed = null;
      const text = await res.text();
      if (text) {
        try { parsed = JSON.parse(text); } catch { parsed = { detail: text.slice(0, 200) }; }
      }
      return { status: res.status, body: parsed };
    } finally {
      clearTimeout(timer);
    }
  }

  /**
   * @param {string} method @param {string} path @param {*} [body]
   * @returns {Promise<*>} the JSON body of a 2xx answer
   */
  async json(method, path, body) {
    let res;
    try {
      res = await this.raw(method, path, body);
    } catch (err) {
      throw new ApiError(0, `the server could not be reached (${err && err.name === 'AbortError' ? 'timed out' : 'network error'})`);
    }
    if (res.status < 200 || res.status >= 300) throw new ApiError(res.status, detailOf(res.body, res.status));
    return res.body;
  }

  /** @param {string} studyId @returns {Promise<*>} the public study description */
  study(studyId) { return this.json('GET', `/api/studies/${encodeURIComponent(studyId)}`); }

  /**
   * @param {string} studyId
   * @param {{consent: true, external?: Record<string, string>, screen?: object, user_agent?: string}} body
   * @returns {Promise<{session_id: string, token: string}>}
   */
  startSession(studyId, body) { return this.json('POST', `/api/studies/${encodeURIComponent(studyId)}/sessions`, body); }

  /** @param {string} sessionId @returns {Promise<SessionState>} */
  session(sessionId) { return this.json('GET', `/api/sessions/${encodeURIComponent(sessionId)}`); }

  /** @param {string} sessionId @param {Record<string, *>} answers @returns {Promise<*>} */
  questionnaire(sessionId, answers) {
    return this.json('PUT', `/api/sessions/${encodeURIComponent(sessionId)}/questionnaire`, { answers });
  }

  /**
   * One attempt to store a rating, classified for the outbox.
   * @param {string} sessionId
   * @param {number} trialId
   * @param {object} body
   * @returns {Promise<import('./outbox.js').SendResult>}
   */
  async putRating(sessionId, trialId, body) {
    let res;
    try {
      res = await this.raw('PUT', `/api/sessions/${encodeURIComponent(sessionId)}/trials/${trialId}/rating`, body);
    } catch (err) {
      return { outcome: 'retry', status: 0, detail: 'network error' };
    }
    const { status } = res;
    if (status >= 200 && status < 300) return { outcome: 'ack', status };
    const detail = detailOf(res.body, status);
    if (status === 409) return { outcome: 'conflict', status, detail };
    if (status === 408 || status === 429 || status >= 500) return { outcome: 'retry', status, detail };
    return { outcome: 'reject', status, detail };
  }
}
