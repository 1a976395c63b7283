/**
 * JSON values in localStorage, tolerant of a browser that refuses storage (private mode, quota).
 * One job: read and write; it never throws, so the study keeps running without persistence.
 * @module storage
 */

/**
 * @typedef {object} KeyValueStore
 * @property {(key: string) => (string|null)} getItem
 * @property {(key: string, value: string) => void} setItem
 * @property {(key: string) => void} removeItem
 */

/** An in-memory store with the localStorage interface (the fallback, and a test double). */
export class MemoryStore {
  constructor() {
    /** @type {Map<string, string>} */
    this.map = new Map();
  }
  /** @param {string} key */
  getItem(key) { return this.map.has(key) ? /** @type {string} */ (this.map.get(key)) : null; }
  /** @param {string} key @param {string} value */
  setItem(key, value) { this.map.set(key, String(value)); }
  /** @param {string} key */
  removeItem(key) { this.map.delete(key); }
}

/**
 * The page's localStorage, or a MemoryStore when it is unavailable.
 * @returns {{store: KeyValueStore, persistent: boolean}}
 */
export function defaultStore() {
  try {
    const probe = '__meshstudy_probe__';
    window.localStorage.setItem(probe, '1');
    window.localStorage.removeItem(probe);
    return { store: window.localStorage, persistent: true };
  } catch {
    return { store: new MemoryStore(), persistent: false };
  }
}

/**
 * @param {KeyValueStore} store
 * @param {string} key
 * @param {*} fallback returned when the key is absent or holds invalid JSON
 * @returns {*}
 */
export function readJSON(store, key, fallback) {
  try {
    const raw = store.getItem(key);
    return raw === null ? fallback : JSON.parse(raw);
  } catch {
    return fallback;
  }
}

/**
 * @param {KeyValueStore} store
 * @param {string} key
 * @param {*} value any JSON-serialisable value; `undefined` removes the key
 * @returns {boolean} whether the value was stored
 */
export function writeJSON(store, key, value) {
  try {
    if (value === undefined) store.removeItem(key);
    else store.setItem(key, JSON.stringify(value));
    return true;
  } catch {
    return false;
  }
}
