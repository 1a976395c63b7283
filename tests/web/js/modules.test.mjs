// Unit tests of the page's pure modules under node: interaction recorder, markdown, rendering, checks, api.
import test from 'node:test';
import assert from 'node:assert/strict';
import { InteractionRecorder, quaternionAngleDeg } from '../../../web/js/interaction.js';
import { renderMarkdown } from '../../../web/js/markdown.js';
import { normalizeRendering, framingFov, PAPER_RENDERING } from '../../../web/js/rendering.js';
import { checkWindowSize } from '../../../web/js/capabilities.js';
import { ApiClient, detailOf } from '../../../web/js/api.js';
import { GlbCache } from '../../../web/js/glb-cache.js';

const rotY = (deg) => { const h = (deg * Math.PI) / 360; return [0, Math.sin(h), 0, Math.cos(h)]; };
const cam = (deg, dist = 3) => {
  const a = (deg * Math.PI) / 180;
  return { position: [dist * Math.sin(a), 0, dist * Math.cos(a)], quaternion: rotY(deg), target: [0, 0, 0] };
};

test('quaternion angle', () => {
  assert.ok(Math.abs(quaternionAngleDeg(rotY(0), rotY(30)) - 30) < 1e-9);
  assert.ok(Math.abs(quaternionAngleDeg(rotY(10), rotY(-10)) - 20) < 1e-9);
});

test('recorder: rotations, zooms, extents, first interaction, focus losses', () => {
  let t = 1000;
  const r = new InteractionRecorder({ now: () => t, sampleIntervalMs: 100 });
  r.gestureStart(); // before the clock: ignored
  r.start(cam(0));
  t += 700;
  r.gestureStart();
  for (let d = 5; d <= 40; d += 5) { t += 20; r.cameraChanged(cam(d)); }
  r.gestureEnd();
  t += 50; r.gestureStart(); t += 10; r.cameraChanged(cam(40, 1.5)); r.gestureEnd(); // a zoom
  t += 100; r.gestureStart(); t += 10; r.cameraChanged(cam(40, 1.2)); r.gestureEnd(); // wheel burst: same zoom
  t += 1000; r.gestureStart(); t += 10; r.cameraChanged(cam(40, 2.4)); r.gestureEnd(); // a second zoom
  t += 10; r.gestureStart(); r.gestureEnd(); // a click without motion: nothing
  r.focusLost();
  const s = r.summary({ width: 1280.4, height: 1024 });
  assert.equal(s.time_to_first_interaction_ms, 700);
  assert.equal(s.rotations, 1);
  assert.ok(Math.abs(s.rotation_extent_deg - 40) < 0.01);
  assert.equal(s.zooms, 2);
  assert.ok(Math.abs(s.zoom_extent - (Math.log(3 / 1.2) + Math.log(2))) < 1e-3);
  assert.equal(s.focus_losses, 1);
  assert.deepEqual(s.window, { width: 1280, height: 1024 });
  assert.equal(s.time_on_trial_ms, t - 1000);
  assert.ok(s.camera_samples.every((x) => x.length === 8));
  const times = s.camera_samples.map((x) => x[0]);
  assert.deepEqual(times, [...times].sort((a, b) => a - b));
  assert.equal(r.summary({ width: 1, height: 1 }, 5000).time_on_trial_ms, 5000);
});

test('recorder: no interaction gives null time to first interaction', () => {
  const r = new InteractionRecorder({ now: () => 0 });
  r.start(cam(0));
  assert.equal(r.summary({ width: 1, height: 1 }).time_to_first_interaction_ms, null);
});

test('recorder: camera samples are throttled and bounded over a long trial', () => {
  let t = 0;
  const r = new InteractionRecorder({ now: () => t, sampleIntervalMs: 100, maxSamples: 50 });
  r.start(cam(0));
  r.gestureStart();
  for (let i = 1; i <= 20000; i++) { t += 5; r.cameraChanged(cam(i * 0.01)); }
  r.gestureEnd();
  const s = r.summary({ width: 1, height: 1 }).camera_samples;
  assert.ok(s.length <= 51, `${s.length} samples`);
  assert.ok(s.length >= 20);
  assert.equal(s[s.length - 1][0], t, 'the last state is kept');
  assert.ok(s[1][0] - s[0][0] >= 100, 'throttled');
});

test('markdown escapes html and renders the basics', () => {
  const html = renderMarkdown('# Title\n\nHello <script>alert(1)</script> **you**\n\n- one\n- *two*\n\n[a](javascript:alert(1)) [b](https://x.org)');
  assert.ok(!html.includes('<script>'));
  assert.ok(html.includes('&lt;script&gt;'));
  assert.ok(html.includes('<h2>Title</h2>'));
  assert.ok(html.includes('<strong>you</strong>'));
  assert.ok(html.includes('<ul><li>one</li><li><em>two</em></li></ul>'));
  assert.ok(!html.includes('href="javascript'));
  assert.ok(html.includes('<a href="https://x.org" target="_blank" rel="noopener noreferrer">b</a>'));
});

test('rendering: paper defaults for missing or malformed fields, config values otherwise', () => {
  assert.deepEqual(normalizeRendering(undefined), JSON.parse(JSON.stringify(PAPER_RENDERING)));
  const r = normalizeRendering({ background: '#112233', material: { color: 'red', shininess: 5 }, light: { type: 'directional', position: [0, 1] },
    zoom: { min_distance: 5, max_distance: 2 }, pan: true, canvas: { width: 800, height: 600 } });
  assert.equal(r.background, '#112233');
  assert.equal(r.material.color, PAPER_RENDERING.material.color, 'a non-hex colour falls back');
  assert.equal(r.material.shininess, 5);
  assert.equal(r.light.type, 'directional');
  assert.deepEqual(r.light.position, PAPER_RENDERING.light.position);
  assert.deepEqual(r.zoom, { min_distance: 2, max_distance: 5 });
  assert.equal(r.pan, true);
  assert.deepEqual(r.canvas, { width: 800, height: 600 });
  const z = normalizeRendering({ initial_view: { distance: 10 }, zoom: { min_distance: 1.5, max_distance: 6 } });
  assert.equal(z.zoom.max_distance, 10, 'the initial distance is always inside the zoom range');
});

test('framing fov: the sphere touches the narrower side', () => {
  const half = Math.asin(1 / 2.5);
  assert.ok(Math.abs(framingFov(2.5, 1.5) - (2 * half * 180) / Math.PI) < 1e-9);
  const v = (framingFov(2.5, 0.5) * Math.PI) / 360;
  assert.ok(Math.abs(Math.atan(Math.tan(v) * 0.5) - half) < 1e-9);
});

test('window check names both sizes', () => {
  assert.equal(checkWindowSize({ width: 1366, height: 768 }, { width: 1024, height: 600 }).ok, true);
  const bad = checkWindowSize({ width: 800, height: 500 }, { width: 1024, height: 600 });
  assert.equal(bad.ok, false);
  assert.ok(bad.message.includes('800 × 500') && bad.message.includes('1024 × 600'));
});

test('api client classifies rating answers for the outbox', async () => {
  const answers = [[201, '{}'], [200, '{}'], [409, '{"detail": "already rated"}'], [422, '{"detail": [{"loc": ["body", "score"], "msg": "too big"}]}'],
    [503, ''], [429, '']];
  const api = new ApiClient({ fetch: async () => { const [status, text] = answers.shift(); return { status, text: async () => text }; } });
  const out = [];
  for (let i = 0; i < 6; i++) out.push(await api.putRating('s', 1, {}));
  assert.deepEqual(out.map((o) => o.outcome), ['ack', 'ack', 'conflict', 'reject', 'retry', 'retry']);
  assert.equal(out[3].detail, 'body.score: too big');
  const offline = new ApiClient({ fetch: async () => { throw new TypeError('Failed to fetch'); } });
  assert.equal((await offline.putRating('s', 1, {})).outcome, 'retry');
  assert.equal(detailOf(null, 500), 'the server answered HTTP 500');
});

test('api client sends the bearer token and JSON', async () => {
  let seen;
  const api = new ApiClient({ fetch: async (url, init) => { seen = { url, init }; return { status: 200, text: async () => '{"ok": 1}' }; } });
  api.setToken('tok');
  assert.deepEqual(await api.questionnaire('abc', { a: 1 }), { ok: 1 });
  assert.equal(seen.url, '/api/sessions/abc/questionnaire');
  assert.equal(seen.init.method, 'PUT');
  assert.equal(seen.init.headers.Authorization, 'Bearer tok');
  assert.equal(seen.init.body, '{"answers":{"a":1}}');
});

test('glb cache: one fetch per url, a failure is retried on the next get', async () => {
  let calls = 0;
  let fail = true;
  const cache = new GlbCache({ keep: 2, fetch: async () => { calls++; if (fail) throw new Error('offline'); return { ok: true, arrayBuffer: async () => new ArrayBuffer(4) }; } });
  await assert.rejects(cache.get('/a.glb'));
  await new Promise((r) => setImmediate(r));
  fail = false;
  assert.equal((await cache.get('/a.glb')).byteLength, 4);
  await cache.get('/a.glb');
  assert.equal(calls, 2);
  cache.prefetch(['/b.glb', '/c.glb', null]);
  await new Promise((r) => setImmediate(r));
  assert.equal(cache.entries.size, 2);
});
