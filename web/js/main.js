/**
 * Entry point of web/study.html: find the study id (the page is served at /s/{study_id}; ?study= also
 * works), wire the modules together and start the flow.
 * @module main
 */

import { ApiClient } from './api.js';
import { StudyFlow } from './flow.js';
import { defaultStore } from './storage.js';
import { StudyView } from './view.js';
import { PairViewer } from './viewer.js';

/** @param {Location} loc @returns {string|null} */
export function studyIdFrom(loc) {
  const m = /^\/s\/([^/]+)\/?$/.exec(loc.pathname);
  if (m) return decodeURIComponent(m[1]);
  return new URLSearchParams(loc.search).get('study');
}

const studyId = studyIdFrom(window.location);
const { store } = defaultStore();
const flow = new StudyFlow({
  api: new ApiClient(),
  makeView: (handlers) => new StudyView(handlers),
  makeViewer: (container, settings, hooks, options) => new PairViewer(container, settings, hooks, options),
  store,
  studyId: studyId ?? '',
  query: new URLSearchParams(window.location.search),
});
if (!studyId) flow.view.showError('This link has no study in it: it should look like /s/<study id>. Please check the link you were given.');
else flow.start();
