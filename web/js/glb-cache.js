/**
 * GLB bytes by URL, fetched ahead: the flow prefetches the next trial's meshes while the current one is
 * viewed, so a participant who loses the connection can still rate the next pair. One job: fetch and keep
 * a few ArrayBuffers; a failed fetch is forgotten so the next request retries.
 * @module glb-cache
 */

export class GlbCache {
  /**
   * @param {object} [options]
   * @param {typeof fetch} [options.fetch]
   * @param {number} [options.keep] how many URLs to keep (oldest dropped first; default 8)
   */
  constructor(options = {}) {
    this.fetch = options.fetch ?? ((...a) => globalThis.fetch(...a));
    this.keep = options.keep ?? 8;
    /** @type {Map<string, Promise<ArrayBuffer>>} */
    this.entries = new Map();
  }

  /**
   * @param {string} url
   * @returns {Promise<ArrayBuffer>} the file's bytes (rejects with a message naming the URL)
   */
  get(url) {
    const hit = this.entries.get(url);
    if (hit) {
      this.entries.delete(url);
      this.entries.set(url, hit);
      return hit;
    }
    const promise = (async () => {
      const res = await this.fetch(url);
      if (!res.ok) throw new Error(`${url}: HTTP ${res.status}`);
      return res.arrayBuffer();
    })();
    promise.catch(() => { if (this.entries.get(url) === promise) this.entries.delete(url); });
    this.entries.set(url, promise);
    while (this.entries.size > this.keep) this.entries.delete(/** @type {string} */ (this.entries.keys().next().value));
    return promise;
  }

  /** @param {Array<string|null|undefined>} urls start fetching these now (errors are ignored here) */
  prefetch(urls) {
    for (const url of urls) if (url) this.get(url).catch(() => {});
  }
}
