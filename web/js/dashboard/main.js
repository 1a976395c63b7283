/**
 * The researcher dashboard (/dashboard): sign-in with the researcher token (kept in sessionStorage, sent only
 * in the Authorization header), the studies, a study's progress (refreshed every ~10 s while the tab is
 * visible), its results (MOS, figure, correlations, screening) and the downloads.
 * @module dashboard/main
 */

import { AdminClient, AdminError, resultsQuery } from './api.js';
import { byId, el, setText } from './dom.js';
import { clock, dateTime, ago } from './format.js';
import { renderProgress, resetProgress } from './progress.js';
import { ResultsView } from './results.js';

export const TOKEN_KEY = 'meshstudy.researcher-token';

/** Test hook: `window.meshstudyDashboardConfig = {refreshMs}` set before the page loads. */
const CONFIG = /** @type {{refreshMs?: number}} */ (/** @type {*} */ (window).meshstudyDashboardConfig ?? {});
const REFRESH_MS = CONFIG.refreshMs ?? 10000;

const client = new AdminClient();
const results = new ResultsView(client);

const state = {
  signedIn: false,
  /** @type {string|null} */
  studyId: null,
  /** @type {import('./api.js').Study[]} */
  studies: [],
  /** @type {ReturnType<typeof setTimeout>|null} */
  timer: null,
  inFlight: false,
  updates: 0,
  /** bumped on sign-out and study change, so a late answer of an earlier request is dropped */
  epoch: 0,
};

/** @param {'loading'|'signin'|'dashboard'} name */
function setState(name) { document.body.dataset.state = name; }

/** @returns {string|null} */
function storedToken() {
  try { return sessionStorage.getItem(TOKEN_KEY); } catch { return null; }
}

/** @param {string} message */
function showSignIn(message = '') {
  state.signedIn = false;
  setState('signin');
  byId('dashboard').hidden = true;
  byId('signout-button').hidden = true;
  byId('signin').hidden = false;
  setText('signin-error', message);
  setText('updated-text', '');
  const input = /** @type {HTMLInputElement} */ (byId('token-input'));
  input.value = '';
  input.setAttribute('aria-invalid', message ? 'true' : 'false');
  input.focus();
}

/**
 * Try a token: a study list proves it.
 * @param {string} token
 * @param {boolean} fromStorage
 */
async function signIn(token, fromStorage) {
  client.setToken(token);
  const button = /** @type {HTMLButtonElement} */ (byId('signin-button'));
  button.disabled = true;
  setText('signin-error', '');
  try {
    state.studies = await client.studies();
  } catch (e) {
    client.setToken(null);
    try { sessionStorage.removeItem(TOKEN_KEY); } catch { /* storage off */ }
    const err = /** @type {AdminError} */ (e);
    if (err instanceof AdminError && err.status === 401) {
      showSignIn(fromStorage ? 'The server no longer accepts the saved token (HTTP 401). Please sign in again.'
        : 'Wrong token: the server did not accept it (HTTP 401). Use the researcher token printed by '
          + '"meshstudy demo" or "meshstudy serve".');
    } else {
      showSignIn(`Could not sign in: ${err.message}.`);
    }
    return;
  } finally {
    button.disabled = false;
  }
  try { sessionStorage.setItem(TOKEN_KEY, token); } catch { /* storage off: this page view only */ }
  state.signedIn = true;
  state.epoch++;
  setState('dashboard');
  byId('signin').hidden = true;
  setText('signin-error', '');
  byId('dashboard').hidden = false;
  byId('signout-button').hidden = false;
  renderStudies();
  const wanted = studyFromHash();
  const pick = state.studies.find((s) => s.id === wanted) ?? state.studies[0];
  if (pick) await selectStudy(pick.id, false).catch(reportRefreshError);
  else setText('studies-message', 'No study is loaded on this server: start it with "meshstudy serve CONFIG".');
  stampUpdated();
  schedule();
  if (!fromStorage) byId('studies-title').focus();
}

function signOut(message = 'Signed out.') {
  try { sessionStorage.removeItem(TOKEN_KEY); } catch { /* storage off */ }
  client.setToken(null);
  stop();
  state.epoch++;
  state.studyId = null;
  state.studies = [];
  byId('studies-table').querySelector('tbody')?.replaceChildren();
  byId('study').hidden = true;
  resetProgress();
  results.reset();
  showSignIn(message);
  const err = byId('signin-error');
  err.classList.toggle('info', message === 'Signed out.');
}

/** @returns {string|null} */
function studyFromHash() {
  const m = /^#study=(.+)$/.exec(location.hash);
  if (!m) return null;
  try { return decodeURIComponent(m[1]); } catch { return null; }
}

/** The studies table, rebuilt row by row (only rows that changed are replaced). */
function renderStudies() {
  const tbody = /** @type {HTMLTableSectionElement} */ (byId('studies-table').querySelector('tbody'));
  const fresh = state.studies.map((s) => {
    const current = s.id === state.studyId;
    return el('tr', { 'data-study': s.id, class: current ? 'current' : null, 'aria-current': current ? 'true' : null }, [
      el('th', { scope: 'row', class: 'study-title-cell', text: s.title }),
      el('td', {}, [el('code', { text: s.id })]),
      el('td', {}, [el('span', { class: `badge ${s.is_open ? 'open' : 'closed'}`, text: s.is_open ? 'open' : 'closed' })]),
      el('td', { class: 'num', text: s.sessions }),
      el('td', { class: 'num', text: s.ratings }),
      el('td', { title: s.created_at, text: dateTime(s.created_at) }),
      el('td', { class: 'actions' }, [
        el('button', { type: 'button', class: current ? 'primary small' : 'secondary small', 'data-action': 'view',
          'data-study': s.id, 'aria-pressed': current ? 'true' : 'false', text: current ? 'Shown' : 'Show' }),
        el('button', { type: 'button', class: 'secondary small', 'data-action': s.is_open ? 'close' : 'open',
          'data-study': s.id, text: s.is_open ? 'Close to participants' : 'Open to participants' }),
      ]),
    ]);
  });
  const old = Array.from(tbody.rows);
  fresh.forEach((tr, i) => {
    if (i < old.length) { if (!old[i].isEqualNode(tr)) old[i].replaceWith(tr); } else tbody.append(tr);
  });
  for (let i = fresh.length; i < old.length; i++) old[i].remove();
}

/**
 * @param {string} id
 * @param {boolean} [focus]
 */
async function selectStudy(id, focus = true) {
  const changed = id !== state.studyId;
  state.studyId = id;
  if (changed) {
    state.epoch++;
    resetProgress();
    results.reset();
  }
  const study = state.studies.find((s) => s.id === id);
  history.replaceState(null, '', `#study=${encodeURIComponent(id)}`);
  setText('study-title', study ? study.title : id);
  setText('study-id', `(${id})`);
  byId('study').hidden = false;
  renderStudies();
  if (focus) byId('progress-title').focus();
  await refreshStudy();
  if (changed) void results.load(id);
}

/** Progress and sessions of the chosen study. */
async function refreshStudy() {
  const id = state.studyId;
  if (!id) return;
  const epoch = state.epoch;
  const [progress, sessions] = await Promise.all([client.progress(id), client.sessions(id)]);
  if (epoch !== state.epoch) return;
  renderProgress(progress, sessions);
  results.noteProgress(progress.ratings);
}

/** One refresh: the study list, then the chosen study's progress. */
async function refreshAll() {
  if (state.inFlight || !state.signedIn) return;
  state.inFlight = true;
  const epoch = state.epoch;
  try {
    const studies = await client.studies();
    if (epoch !== state.epoch) return;
    state.studies = studies;
    renderStudies();
    const study = studies.find((s) => s.id === state.studyId);
    if (study) setText('study-title', study.title);
    await refreshStudy();
    if (epoch === state.epoch) stampUpdated();
  } catch (e) {
    const err = /** @type {AdminError} */ (e);
    if (err instanceof AdminError && err.status === 401) {
      signOut('The server no longer accepts your token (HTTP 401). Please sign in again.');
      return;
    }
    setText('updated-text', `update failed at ${clock(new Date())} (${err.message}); retrying`);
    byId('updated').classList.add('stale');
  } finally {
    state.inFlight = false;
  }
}

function stampUpdated() {
  const now = new Date();
  state.updates++;
  const box = byId('updated');
  box.classList.remove('stale');
  box.dataset.updates = String(state.updates);
  setText('updated-text', `updated ${clock(now)}`);
  const last = byId('stat-last-seen');
  if (last.dataset.iso) setText(last, `${dateTime(last.dataset.iso)} (${ago(last.dataset.iso, now)})`);
}

function stop() {
  if (state.timer !== null) clearTimeout(state.timer);
  state.timer = null;
}

/** Next refresh in REFRESH_MS, only while signed in and the tab is visible. */
function schedule() {
  stop();
  if (!state.signedIn || document.visibilityState === 'hidden') return;
  state.timer = setTimeout(async () => {
    state.timer = null;
    await refreshAll();
    schedule();
  }, REFRESH_MS);
}

document.addEventListener('visibilitychange', async () => {
  if (document.visibilityState === 'hidden') { stop(); return; }
  if (!state.signedIn) return;
  await refreshAll();
  schedule();
});

/**
 * A participant's data: export it (JSON, what GET /api/admin/sessions/{id} returns) or, after a confirmation
 * naming the session, delete the session and its ratings (DELETE), then refresh the progress.
 * @param {HTMLButtonElement} button a button of the sessions table with data-session-action and data-session-id
 */
async function sessionAction(button) {
  const sid = button.dataset.sessionId ?? '';
  const action = button.dataset.sessionAction;
  if (!sid || !state.studyId) return;
  const path = `/api/admin/sessions/${encodeURIComponent(sid)}`;
  button.disabled = true;
  try {
    if (action === 'export') {
      const { blob, filename } = await client.file(path, `${state.studyId}-session-${sid}.json`);
      saveBlob(blob, filename);
      setText('sessions-status', `Saved ${filename}.`);
    } else if (action === 'delete') {
      if (!window.confirm(`Delete session ${sid} and all its ratings? This cannot be undone.`)) return;
      const done = await client.json('DELETE', path);
      setText('sessions-status', `Deleted session ${sid} and its ${done.deleted_ratings} rating(s).`);
      await refreshStudy();
    }
  } catch (e) {
    const err = /** @type {AdminError} */ (e);
    if (err instanceof AdminError && err.status === 401) { signOut('The server no longer accepts your token (HTTP 401). Please sign in again.'); return; }
    setText('sessions-status', `Session ${sid}: ${err.message}.`);
  } finally {
    if (button.isConnected) button.disabled = false;
  }
}

/**
 * @param {Blob} blob
 * @param {string} filename
 */
function saveBlob(blob, filename) {
  const url = URL.createObjectURL(blob);
  const a = el('a', { href: url, download: filename, hidden: true });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 60000);
}

/** @type {Record<string, {path: string, name: string, label: string, options?: boolean}>} */
const DOWNLOADS = {
  'ratings-csv': { path: 'ratings.csv', name: 'ratings.csv', label: 'The ratings CSV' },
  'ratings-json': { path: 'ratings', name: 'ratings.json', label: 'The ratings JSON' },
  'mos-csv': { path: 'mos.csv', name: 'mos.csv', label: 'The MOS CSV', options: true },
  'correlations-csv': { path: 'correlations.csv', name: 'correlations.csv', label: 'The correlations CSV', options: true },
  'report-html': { path: 'report.html', name: 'report.html', label: 'The HTML report', options: true },
};

/** @param {HTMLButtonElement} button */
async function download(button) {
  const kind = button.dataset.download ?? '';
  const spec = DOWNLOADS[kind];
  const id = state.studyId;
  if (!spec || !id) return;
  const query = spec.options ? `?${resultsQuery(results.options())}` : '';
  const path = `/api/admin/studies/${encodeURIComponent(id)}/${spec.path}${query}`;
  button.disabled = true;
  button.setAttribute('aria-busy', 'true');
  setText('download-status', `Downloading ${spec.label.replace(/^The /, 'the ')}…`);
  try {
    const { blob, filename } = await client.file(path, `${id}-${spec.name}`);
    saveBlob(blob, filename);
    const size = blob.size < 1000 ? `${blob.size} B` : `${(blob.size / 1000).toFixed(1)} kB`;
    setText('download-status', `Saved ${filename} (${size}).`);
  } catch (e) {
    const err = /** @type {AdminError} */ (e);
    if (err instanceof AdminError && err.status === 401) { signOut('The server no longer accepts your token (HTTP 401). Please sign in again.'); return; }
    setText('download-status', err instanceof AdminError && err.status === 404
      ? `${spec.label} is not available on this server (HTTP 404: ${err.message}).`
      : `${spec.label} could not be downloaded: ${err.message}.`);
  } finally {
    button.disabled = false;
    button.removeAttribute('aria-busy');
  }
}

/**
 * @param {string} id
 * @param {boolean} open
 * @param {HTMLButtonElement} button
 */
async function setOpen(id, open, button) {
  button.disabled = true;
  try {
    const updated = await client.setOpen(id, open);
    state.studies = state.studies.map((s) => (s.id === id ? updated : s));
    renderStudies();
    setText('studies-message', `"${updated.title}" is now ${updated.is_open ? 'open: participants can take part'
      : 'closed: participants get "not found" and no new session starts'}.`);
    const again = /** @type {HTMLButtonElement|null} */ (
      byId('studies-table').querySelector(`tr[data-study="${CSS.escape(id)}"] button[data-action]:not([data-action="view"])`));
    again?.focus();
  } catch (e) {
    const err = /** @type {AdminError} */ (e);
    if (err instanceof AdminError && err.status === 401) { signOut('The server no longer accepts your token (HTTP 401). Please sign in again.'); return; }
    setText('studies-message', `Could not change the study: ${err.message}.`);
    button.disabled = false;
  }
}

function init() {
  byId('signin-form').addEventListener('submit', (ev) => {
    ev.preventDefault();
    const token = /** @type {HTMLInputElement} */ (byId('token-input')).value.trim();
    if (!token) { showSignIn('Enter the researcher token.'); return; }
    void signIn(token, false);
  });
  byId('signout-button').addEventListener('click', () => signOut());
  byId('studies-table').addEventListener('click', (ev) => {
    const button = /** @type {HTMLElement} */ (ev.target).closest('button[data-action]');
    if (!(button instanceof HTMLButtonElement)) return;
    const id = button.dataset.study ?? '';
    const action = button.dataset.action;
    if (action === 'view') void selectStudy(id).catch(reportRefreshError);
    else void setOpen(id, action === 'open', button);
  });
  byId('sessions-table').addEventListener('click', (ev) => {
    const button = /** @type {HTMLElement} */ (ev.target).closest('button[data-session-action]');
    if (button instanceof HTMLButtonElement) void sessionAction(button);
  });
  byId('downloads').addEventListener('click', (ev) => {
    const button = /** @type {HTMLElement} */ (ev.target).closest('button[data-download]');
    if (button instanceof HTMLButtonElement) void download(button);
  });
  results.bind(() => state.studyId, (err) => {
    if (err.status === 401) signOut('The server no longer accepts your token (HTTP 401). Please sign in again.');
  });
  const token = storedToken();
  if (token) void signIn(token, true);
  else showSignIn();
}

/** @param {*} e */
function reportRefreshError(e) {
  const err = /** @type {AdminError} */ (e);
  if (err instanceof AdminError && err.status === 401) { signOut('The server no longer accepts your token (HTTP 401). Please sign in again.'); return; }
  setText('studies-message', `Could not load the study: ${err.message}.`);
}

init();
