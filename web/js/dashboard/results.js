/**
 * The results section: screening / z-score options, counts and notes, the MOS-against-metric figure (metric,
 * colour and log-axis controls), and the MOS, correlation, comparison and screening tables, from
 * GET /api/admin/studies/{id}/results. A 404 (a server without the results API) says so and shows nothing else.
 * @module dashboard/results
 */

import { AdminError } from './api.js';
import { scatterChart } from './charts.js';
import { byId, el, setText } from './dom.js';
import { DASH, clock, dateTime, fixed, interval, sig } from './format.js';
import { SortableTable } from './table.js';

/**
 * @typedef {{stimulus_id: number, model: string, variant: string, family: (string|null), distortion: (string|null),
 *            is_reference: boolean, n: number, mos: (number|null), sd: (number|null), ci_low: (number|null),
 *            ci_high: (number|null), dmos: (number|null), metrics: Record<string, number|null>}} StimulusResult
 * @typedef {{metric: string, version: string, model: (string|null), family: (string|null), n: number,
 *            pearson: number, pearson_ci: number[], pearson_mapped: number, pearson_mapped_ci: number[],
 *            spearman: number, spearman_ci: number[], kendall: number, kendall_ci: number[], rmse_mapped: number,
 *            notes: string[]}} Correlation
 */

/** The metric shown first when the study has it: the paper's. */
const PREFERRED_METRIC = 'ase';

/** @param {string|null} v @returns {string} */
const pooled = (v) => (v === null || v === undefined ? 'all' : v);

/** @param {number|null|undefined} r @param {number[]|null|undefined} ci @returns {HTMLElement} */
function withCi(r, ci) {
  return el('span', { class: 'r' }, [fixed(r), ' ', el('span', { class: 'ci', text: ci ? interval(ci[0], ci[1]) : '' })]);
}

/** @param {number|null|undefined} p @returns {string} */
function pValue(p) {
  if (typeof p !== 'number' || !Number.isFinite(p)) return DASH;
  return p < 0.001 ? '< 0.001' : p.toFixed(3);
}

/**
 * The group a stimulus is coloured by.
 * @param {StimulusResult} s
 * @param {string} by 'model' | 'family'
 * @returns {string}
 */
export function groupOf(s, by) {
  if (by === 'family') return s.family ?? (s.is_reference ? 'reference' : 'no family');
  return s.model;
}

/**
 * Metric names in the order the server lists them (first seen first).
 * @param {{stimuli: StimulusResult[], correlations: Correlation[]}} r
 * @returns {string[]}
 */
export function metricNames(r) {
  const names = new Set();
  for (const s of r.stimuli) for (const k of Object.keys(s.metrics ?? {})) names.add(k);
  for (const c of r.correlations) names.add(c.metric);
  return Array.from(names);
}

/**
 * Whether a correlation row belongs to the chosen rows of the table.
 * @param {Correlation} c
 * @param {string} group 'all' | 'pooled' | 'per-model' | 'per-family'
 * @returns {boolean}
 */
export function correlationGroup(c, group) {
  if (group === 'pooled') return c.model === null && c.family === null;
  if (group === 'per-model') return c.model !== null && c.family === null;
  if (group === 'per-family') return c.family !== null;
  return true;
}

export class ResultsView {
  /** @param {import('./api.js').AdminClient} client */
  constructor(client) {
    this.client = client;
    /** @type {*} */
    this.data = null;
    this.seq = 0;
    /** @type {SortableTable|null} */
    this.mosTable = null;
    /** @type {{key: (string|null), dir: number}} */
    this.mosSort = { key: 'model', dir: 1 };
    /** @type {SortableTable|null} */
    this.corrTable = null;
    /** @type {SortableTable|null} */
    this.cmpTable = null;
    /** @type {SortableTable|null} */
    this.screeningTable = null;
    /** @type {() => (string|null)} */
    this.studyId = () => null;
    /** @type {(err: AdminError) => void} */
    this.onError = () => {};
    /** trial ratings in the latest progress, and when the shown results were asked for */
    /** @type {number|null} */
    this.latestRatings = null;
    /** @type {number|null} */
    this.ratingsAtLoad = null;
    this.statusText = '';
  }

  /** @param {string} text the status line, with a note when ratings arrived since the shown results */
  setStatus(text) {
    this.statusText = text;
    const fresh = this.data && this.latestRatings !== null && this.ratingsAtLoad !== null
      ? this.latestRatings - this.ratingsAtLoad : 0;
    setText('results-status', fresh > 0
      ? `${text} ${fresh} new rating${fresh === 1 ? '' : 's'} since: Recompute to include ${fresh === 1 ? 'it' : 'them'}.`
      : text);
  }

  /**
   * The progress refresh tells how many trial ratings the study has now.
   * @param {number} ratings
   */
  noteProgress(ratings) {
    this.latestRatings = ratings;
    if (this.data) this.setStatus(this.statusText);
  }

  /**
   * @param {() => (string|null)} studyId
   * @param {(err: AdminError) => void} onError
   */
  bind(studyId, onError) {
    this.studyId = studyId;
    this.onError = onError;
    byId('results-options').addEventListener('submit', (ev) => {
      ev.preventDefault();
      const id = this.studyId();
      if (id) void this.load(id);
    });
    for (const id of ['opt-screening', 'opt-zscore']) {
      byId(id).addEventListener('change', () => {
        const study = this.studyId();
        if (study) void this.load(study);
      });
    }
    byId('corr-group').addEventListener('change', () => { if (this.data) this.renderCorrelations(); });
    for (const id of ['metric-select', 'colour-select', 'log-scale']) {
      byId(id).addEventListener('change', () => {
        if (!this.data) return;
        this.drawScatter();
        if (id === 'metric-select') this.buildMosTable();
      });
    }
  }

  /** @returns {{screening: string, zscore: boolean}} */
  options() {
    return {
      screening: /** @type {HTMLSelectElement} */ (byId('opt-screening')).value,
      zscore: /** @type {HTMLInputElement} */ (byId('opt-zscore')).checked,
    };
  }

  reset() {
    this.seq++;
    this.data = null;
    this.latestRatings = null;
    this.ratingsAtLoad = null;
    byId('results-body').hidden = true;
    byId('results').removeAttribute('aria-busy');
    this.setStatus('');
    byId('metric-select').replaceChildren();
    byId('scatter-chart').replaceChildren();
    for (const t of [this.mosTable, this.corrTable, this.cmpTable, this.screeningTable]) t?.setRows([]);
  }

  /** @param {string} id */
  async load(id) {
    const seq = ++this.seq;
    const options = this.options();
    const ratingsAtLoad = this.latestRatings;
    const section = byId('results');
    section.setAttribute('aria-busy', 'true');
    this.setStatus('Computing the results…');
    try {
      const data = await this.client.results(id, options);
      if (seq !== this.seq) return;
      this.data = data;
      this.ratingsAtLoad = ratingsAtLoad;
      this.render();
    } catch (e) {
      if (seq !== this.seq) return;
      const err = /** @type {AdminError} */ (e);
      this.data = null;
      byId('results-body').hidden = true;
      if (err instanceof AdminError && err.status === 404) {
        this.setStatus(`Results are not available on this server (HTTP 404: ${err.message}).`);
      } else {
        this.setStatus(`The results could not be computed: ${err.message}.`);
      }
      if (err instanceof AdminError) this.onError(err);
    } finally {
      if (seq === this.seq) section.removeAttribute('aria-busy');
    }
  }

  render() {
    const r = this.data;
    const opts = r.options ?? {};
    const when = r.generated_at ? new Date(r.generated_at) : new Date();
    const screening = opts.screening === 'none' ? 'no screening' : `screening ${String(opts.screening ?? '').toUpperCase()}`;
    const rated = r.stimuli.filter((/** @type {StimulusResult} */ s) => s.n > 0).length;
    if (!r.stimuli.length || r.counts.ratings_used === 0 || rated === 0) {
      byId('results-body').hidden = true;
      this.setStatus('No ratings yet: the results appear once participants have rated trials.');
      return;
    }
    this.setStatus(`Computed at ${Number.isNaN(when.getTime()) ? dateTime(r.generated_at) : clock(when)} `
      + `(${screening}, z-scores ${opts.zscore ? 'on' : 'off'}).`);
    byId('results-body').hidden = false;
    setText('count-observers', r.counts.observers);
    setText('count-rejected', r.counts.observers_rejected);
    setText('count-ratings', r.counts.ratings_used);
    byId('results-notes').replaceChildren(...(r.notes ?? []).map((/** @type {string} */ n) => el('li', { text: n })));

    const select = /** @type {HTMLSelectElement} */ (byId('metric-select'));
    const names = metricNames(r);
    const keep = select.value;
    select.replaceChildren(...names.map((n) => el('option', { value: n, text: n })));
    if (names.includes(keep)) select.value = keep;
    else if (names.includes(PREFERRED_METRIC)) select.value = PREFERRED_METRIC;
    this.drawScatter();
    this.buildMosTable();
    this.renderCorrelations();
    this.renderComparisons();
    this.renderScreening();
  }

  /** @returns {string} */
  metric() { return /** @type {HTMLSelectElement} */ (byId('metric-select')).value; }

  drawScatter() {
    const r = this.data;
    const metric = this.metric();
    const by = /** @type {HTMLSelectElement} */ (byId('colour-select')).value;
    const log = /** @type {HTMLInputElement} */ (byId('log-scale')).checked;
    /** @type {StimulusResult[]} */
    const stimuli = r.stimuli;
    const groups = Array.from(new Set(stimuli.map((s) => groupOf(s, by))));
    const points = stimuli.map((s) => ({
      id: s.stimulus_id, x: s.metrics?.[metric] ?? null, y: s.mos, lo: s.ci_low, hi: s.ci_high,
      group: groupOf(s, by), label: `${s.model} / ${s.variant}`,
    }));
    const chart = scatterChart(points, {
      log, xLabel: metric || 'metric', yLabel: 'MOS (95 % CI)', groups,
      title: `MOS with 95 % confidence intervals against ${metric}${log ? ' (log scale)' : ''}, by ${by}`,
    });
    chart.svg.dataset.metric = metric;
    byId('scatter-chart').replaceChildren(chart.svg);
    const parts = [`${chart.shown} of ${points.length} stimuli shown.`];
    const missing = chart.omitted - chart.nonPositive;
    if (missing > 0) parts.push(`${missing} without a MOS or a value of ${metric}.`);
    if (chart.nonPositive > 0) parts.push(`${chart.nonPositive} with ${metric} ≤ 0 left out of the log axis.`);
    /** @type {Correlation[]} */
    const corr = r.correlations.filter((/** @type {Correlation} */ c) => c.metric === metric && c.family === null);
    const top = corr.filter((c) => c.model === null);
    for (const c of (top.length ? top : corr).slice(0, 4)) {
      parts.push(`${c.model === null ? 'All models' : c.model}, pooled over families: Pearson r = ${fixed(c.pearson)} `
        + `${interval(c.pearson_ci?.[0], c.pearson_ci?.[1])} (n = ${c.n}).`);
    }
    setText('scatter-caption', parts.join(' '));
  }

  buildMosTable() {
    const metric = this.metric();
    if (this.mosTable) this.mosSort = { key: this.mosTable.sortKey, dir: this.mosTable.sortDir };
    const table = /** @type {HTMLTableElement} */ (byId('mos-table'));
    table.replaceChildren(el('caption', { class: 'visually-hidden', text: 'Mean opinion score per stimulus' }));
    /** @type {import('./table.js').Column[]} */
    const columns = [
      { key: 'model', label: 'Model', rowHeader: true },
      { key: 'variant', label: 'Variant', render: (s) => s.variant + (s.is_reference ? ' (reference)' : '') },
      { key: 'family', label: 'Family', render: (s) => s.family ?? DASH },
      { key: 'distortion', label: 'Distortion', render: (s) => s.distortion ?? DASH },
      { key: 'n', label: 'N', numeric: true },
      { key: 'mos', label: 'MOS', numeric: true, render: (s) => fixed(s.mos) },
      { key: 'sd', label: 'SD', numeric: true, render: (s) => fixed(s.sd) },
      { key: 'ci', label: '95 % CI', numeric: true, value: (s) => s.ci_low, title: 'Student t confidence interval of the MOS',
        render: (s) => interval(s.ci_low, s.ci_high) },
      { key: 'dmos', label: 'DMOS', numeric: true, title: 'difference to the hidden reference', render: (s) => fixed(s.dmos) },
    ];
    if (metric) {
      columns.push({ key: `metric:${metric}`, label: metric, numeric: true, value: (s) => s.metrics?.[metric] ?? null,
        render: (s) => sig(s.metrics?.[metric]) });
    }
    // the strain viewer (web/strain.html): where the metric sees the difference, for each processed stimulus
    columns.push({ key: 'strain', label: 'Strain map', title: 'per-face strain beside the reference',
      value: (s) => (s.is_reference ? null : s.stimulus_id),
      render: (s) => (s.is_reference ? '' : el('a', { class: 'strain-link',
        href: `/web/strain.html?stimulus=${encodeURIComponent(s.stimulus_id)}`, text: 'view',
        'aria-label': `strain map of ${s.model} / ${s.variant}` })) });
    const key = columns.some((c) => c.key === this.mosSort.key) ? this.mosSort.key : 'model';
    this.mosTable = new SortableTable(table, columns, { key: key ?? 'model', dir: this.mosSort.dir,
      rowKey: (s) => String(s.stimulus_id) });
    this.mosTable.setRows(this.data.stimuli);
  }

  renderCorrelations() {
    if (!this.corrTable) {
      const table = /** @type {HTMLTableElement} */ (byId('corr-table'));
      table.replaceChildren(el('caption', { class: 'visually-hidden', text: 'Correlation of MOS with each metric' }));
      /** @type {import('./table.js').Column[]} */
      const columns = [
        { key: 'metric', label: 'Metric', rowHeader: true, render: (c) => el('span', {}, [c.metric, ' ',
          el('span', { class: 'muted', text: c.version ? `v${c.version}` : '' })]) },
        { key: 'model', label: 'Model', value: (c) => pooled(c.model) },
        { key: 'family', label: 'Family', value: (c) => pooled(c.family) },
        { key: 'n', label: 'N', numeric: true },
        { key: 'pearson', label: 'Pearson', numeric: true, render: (c) => withCi(c.pearson, c.pearson_ci) },
        { key: 'pearson_mapped', label: 'Pearson (mapped)', numeric: true,
          render: (c) => withCi(c.pearson_mapped, c.pearson_mapped_ci) },
        { key: 'spearman', label: 'Spearman', numeric: true, render: (c) => withCi(c.spearman, c.spearman_ci) },
        { key: 'kendall', label: 'Kendall', numeric: true, render: (c) => withCi(c.kendall, c.kendall_ci) },
        { key: 'rmse_mapped', label: 'RMSE (mapped)', numeric: true, render: (c) => fixed(c.rmse_mapped) },
        { key: 'notes', label: 'Notes', value: (c) => (c.notes ?? []).join('; ') || null,
          render: (c) => (c.notes ?? []).join('; ') },
      ];
      this.corrTable = new SortableTable(table, columns, { key: 'metric', dir: 1 });
    }
    /** @type {Correlation[]} */
    const all = this.data.correlations;
    const group = /** @type {HTMLSelectElement} */ (byId('corr-group')).value;
    const rows = all.filter((c) => correlationGroup(c, group));
    setText('corr-count', `${rows.length} of ${all.length} rows`);
    // pooled rows (model, family = all) first within a metric, as the paper's Table 2 before Table 1
    const ordered = rows.slice().sort((a, b) => (a.model === null ? 0 : 1) - (b.model === null ? 0 : 1)
      || (a.family === null ? 0 : 1) - (b.family === null ? 0 : 1));
    this.corrTable.setRows(ordered);
    byId('corr-empty').hidden = all.length > 0;
  }

  renderComparisons() {
    if (!this.cmpTable) {
      const table = /** @type {HTMLTableElement} */ (byId('cmp-table'));
      table.replaceChildren(el('caption', { class: 'visually-hidden',
        text: "Williams' test of two dependent correlations (they share the MOS)" }));
      this.cmpTable = new SortableTable(table, [
        { key: 'metric_a', label: 'Metric A', rowHeader: true },
        { key: 'metric_b', label: 'Metric B' },
        { key: 'model', label: 'Model', value: (c) => pooled(c.model) },
        { key: 'family', label: 'Family', value: (c) => pooled(c.family) },
        { key: 'n', label: 'N', numeric: true },
        { key: 'r_a', label: 'r (A)', numeric: true, render: (c) => fixed(c.r_a) },
        { key: 'r_b', label: 'r (B)', numeric: true, render: (c) => fixed(c.r_b) },
        { key: 't', label: 't', numeric: true, render: (c) => fixed(c.t) },
        { key: 'p_value', label: 'p', numeric: true, render: (c) => pValue(c.p_value),
          cellClass: (c) => (typeof c.p_value === 'number' && c.p_value < 0.05 ? 'significant' : null) },
      ], { key: 'p_value', dir: 1 });
    }
    const rows = this.data.comparisons ?? [];
    this.cmpTable.setRows(rows);
    byId('cmp-empty').hidden = rows.length > 0;
  }

  renderScreening() {
    if (!this.screeningTable) {
      const table = /** @type {HTMLTableElement} */ (byId('screening-table'));
      table.replaceChildren(el('caption', { class: 'visually-hidden', text: 'Observer screening, one row per observer' }));
      this.screeningTable = new SortableTable(table, [
        { key: 'session_id', label: 'Session', rowHeader: true,
          render: (s) => el('code', { title: s.session_id, text: String(s.session_id).slice(0, 8) }) },
        { key: 'external_pid', label: 'Participant id', render: (s) => s.external_pid ?? DASH },
        { key: 'n', label: 'N', numeric: true },
        { key: 'p', label: 'P', numeric: true, title: 'ratings above the upper BT.500 bound' },
        { key: 'q', label: 'Q', numeric: true, title: 'ratings below the lower BT.500 bound' },
        { key: 'rejected', label: 'Rejected', value: (s) => (s.rejected ? 1 : 0),
          render: (s) => el('span', { class: `badge ${s.rejected ? 'rejected' : 'kept'}`, text: s.rejected ? 'rejected' : 'kept' }) },
        { key: 'reason', label: 'Reason', render: (s) => s.reason || DASH },
      ], { key: 'rejected', dir: -1, rowKey: (s) => s.session_id });
    }
    const rows = this.data.screening ?? [];
    this.screeningTable.setRows(rows);
    byId('screening-empty').hidden = rows.length > 0;
  }
}
