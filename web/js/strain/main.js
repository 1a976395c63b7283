/**
 * The strain viewer (/web/strain.html?stimulus=<id>&metric=ase): the reference in grey, as participants see
 * it, beside the processed stimulus coloured by the metric's per-face map, one camera for both. The
 * researcher token comes from the dashboard's sessionStorage entry (sign in there first); it is sent only in
 * the Authorization header. Everything from the server is inserted as text.
 * Signals for tests on #stage: `data-rendered` (both meshes drawn), `data-metric` (the metric drawn).
 * @module strain/main
 */

import { AdminClient, AdminError } from '../dashboard/api.js';
import { byId, el, setText } from '../dashboard/dom.js';
import { sig } from '../dashboard/format.js';
import { normalizeRendering } from '../rendering.js';
import { legendSvg } from './legend.js';
import { StrainViewer } from './viewer.js';

/** The dashboard's key (web/js/dashboard/main.js TOKEN_KEY); not imported, since that module runs the dashboard. */
const TOKEN_KEY = 'meshstudy.researcher-token';

/** @param {string} message @param {boolean} [error] */
function status(message, error = false) {
  const node = byId('status');
  setText(node, message);
  node.classList.toggle('error', error);
}

/** @returns {string|null} */
function readToken() {
  try { return sessionStorage.getItem(TOKEN_KEY); } catch { return null; }
}

/** @param {*} e @returns {string} */
function reason(e) {
  if (e instanceof AdminError) return e.status ? `${e.detail} (HTTP ${e.status})` : e.detail;
  return e instanceof Error ? e.message : String(e);
}

/**
 * @param {URLSearchParams} params
 * @returns {{stimulus: number|null, metric: string, scale: string}}
 */
export function parseQuery(params) {
  const raw = params.get('stimulus') ?? '';
  const stimulus = /^[1-9][0-9]{0,9}$/.test(raw) ? Number(raw) : null;
  return { stimulus, metric: params.get('metric') || 'ase', scale: params.get('scale') === 'sqrt' ? 'sqrt' : 'linear' };
}

async function start() {
  const { stimulus, metric: firstMetric, scale: firstScale } = parseQuery(new URLSearchParams(window.location.search));
  if (stimulus === null) {
    status('No stimulus chosen: open this page from the MOS table of the dashboard, or add ?stimulus=<id> to the address.', true);
    return;
  }
  const token = readToken();
  if (!token) {
    const node = byId('status');
    node.classList.add('error');
    node.replaceChildren('Not signed in: sign in on the ', el('a', { href: '/dashboard', text: 'dashboard' }),
      ' in this tab first (the researcher token is kept for this tab only), then open this page again.');
    return;
  }
  const client = new AdminClient();
  client.setToken(token);
  const base = `/api/admin/stimuli/${stimulus}`;
  const select = /** @type {HTMLSelectElement} */ (byId('metric-select'));
  const sqrt = /** @type {HTMLInputElement} */ (byId('sqrt-scale'));
  sqrt.checked = firstScale === 'sqrt';
  const scaleQuery = () => (sqrt.checked ? '&scale=sqrt' : '');
  const stage = byId('stage');
  /** @type {StrainViewer|null} */
  let viewer = null;
  let seq = 0;

  /** @param {string} url @returns {Promise<ArrayBuffer>} */
  const fetchBuffer = async (url) => {
    if (url.startsWith('/api/admin/')) {
      const res = await client.send('GET', url, undefined, 'model/gltf-binary');
      if (!res.ok) {
        let detail = `HTTP ${res.status}`;
        try { detail = (await res.json()).detail ?? detail; } catch { /* not JSON */ }
        throw new AdminError(res.status, String(detail));
      }
      return res.arrayBuffer();
    }
    const res = await fetch(url, { credentials: 'omit', referrerPolicy: 'no-referrer' });
    if (!res.ok) throw new Error(`HTTP ${res.status}`);
    return res.arrayBuffer();
  };

  /** @param {string} metric @param {boolean} keepView */
  const load = async (metric, keepView) => {
    const mine = ++seq;
    select.disabled = true;
    sqrt.disabled = true;
    status(`Computing the per-face ${metric} map…`);
    stage.dataset.metric = '';
    try {
      const summary = await client.json('GET', `${base}/strain.json?metric=${encodeURIComponent(metric)}${scaleQuery()}`);
      if (mine !== seq) return;
      showSummary(summary, select);
      byId('viewer-section').hidden = false;
      if (!viewer) viewer = new StrainViewer(stage, normalizeRendering(summary.rendering), { fetchBuffer });
      const strainUrl = `${base}/strain.glb?metric=${encodeURIComponent(summary.metric)}${scaleQuery()}`;
      viewer.coloured = new Set([strainUrl]);
      const ok = await viewer.showKeepingView(
        { left: `/api/stimuli/${Number(summary.reference_stimulus_id)}.glb`, right: strainUrl }, keepView);
      if (!ok || mine !== seq) return;
      stage.dataset.metric = summary.metric;
      stage.dataset.scale = summary.scale.transform ?? 'linear';
      status(`Per-face ${summary.metric} of ${summary.faces} faces; colours span 0 to ${sig(summary.scale.max)} `
        + `(${summary.scale.normalisation}${summary.scale.transform === 'sqrt' ? ', square-root scale' : ''}).`);
      const url = new URL(window.location.href);
      url.searchParams.set('metric', summary.metric);
      if (sqrt.checked) url.searchParams.set('scale', 'sqrt'); else url.searchParams.delete('scale');
      window.history.replaceState(null, '', url);
    } catch (e) {
      if (mine !== seq) return;
      if (e instanceof AdminError && e.status === 401) {
        try { sessionStorage.removeItem(TOKEN_KEY); } catch { /* storage off */ }
      }
      status(`Could not show the strain map: ${reason(e)}`, true);
    } finally {
      if (mine === seq) {
        select.disabled = select.options.length === 0;
        sqrt.disabled = false;
      }
    }
  };

  select.addEventListener('change', () => { load(select.value, true); });
  sqrt.addEventListener('change', () => { load(select.value || firstMetric, true); });
  await load(firstMetric, false);
}

/**
 * @param {*} s the strain.json summary
 * @param {HTMLSelectElement} select
 */
function showSummary(s, select) {
  const names = Array.isArray(s.metrics) ? s.metrics.map(String) : [String(s.metric)];
  if (select.options.length !== names.length) {
    select.replaceChildren(...names.map((n) => el('option', { value: n, text: n })));
  }
  select.value = String(s.metric);
  const title = s.label ? String(s.label) : `${s.model} / ${s.variant}`;
  setText('title', `Strain viewer: ${title}`);
  document.title = `Strain: ${title} – meshstudy`;
  setText('label-right', `Processed, coloured by per-face ${s.metric}`);
  setText('legend-metric', String(s.metric));
  setText('fact-stimulus', `${s.stimulus_id}${s.label ? ` (${s.label})` : ''}`);
  setText('fact-variant', `${s.model} / ${s.variant}${s.distortion ? ` (${s.distortion})` : ''}`);
  setText('fact-value', `${s.metric} = ${s.value === null ? 'undefined' : sig(s.value)}`);
  setText('fact-faces', `${s.faces}${s.faces_without_value ? ` (${s.faces_without_value} without a value, grey)` : ''}`);
  byId('legend').replaceChildren(legendSvg(s.scale, s.histogram, String(s.metric)));
  const above = s.scale.faces_above_max;
  setText('legend-note', `${s.scale.colormap}, from 0 to the ${s.scale.normalisation.replace(/^p/, '')}th percentile of the `
    + `${s.scale.faces_above_zero} faces with a value above 0 (${sig(s.scale.max)}), so that a few extreme faces do not `
    + `wash the map out; ${above} faces `
    + `above it take the top colour (largest value ${sig(s.scale.value_max)}). Bars: faces per bin, log scale.`);
}

start().catch((e) => status(`The strain viewer failed: ${reason(e)}`, true));
