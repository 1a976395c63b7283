/**
 * The strain viewer's pair viewer: the participant page's PairViewer (one camera, one OrbitControls, two
 * scissored views), except that the GLBs named in `coloured` keep their per-face colours (the strain map)
 * instead of the study's grey material. The reference side is drawn exactly as participants see it.
 * @module strain/viewer
 */

import * as THREE from 'three';
import { PairViewer, MeshLoadError } from '../viewer.js';

export class StrainViewer extends PairViewer {
  /**
   * @param {HTMLElement} container
   * @param {import('../rendering.js').RenderSettings} settings
   * @param {{fetchBuffer?: (url: string) => Promise<ArrayBuffer>}} [options]
   */
  constructor(container, settings, options = {}) {
    super(container, settings, {}, options);
    /** @type {Set<string>} urls whose vertex colours are kept */
    this.coloured = new Set();
  }

  /**
   * Show the pair and keep the current camera (a metric change must not move the view).
   * @param {import('../viewer.js').PairUrls} urls
   * @param {boolean} keepView
   * @returns {Promise<boolean>}
   */
  async showKeepingView(urls, keepView) {
    const position = this.camera.position.clone();
    const target = this.controls.target.clone();
    const up = this.camera.up.clone();
    const ok = await this.show(urls, { referenceSide: 'left' });
    if (ok && keepView) {
      this.camera.position.copy(position);
      this.camera.up.copy(up);
      this.controls.target.copy(target);
      this.controls.update();
      this.render();
    }
    return ok;
  }

  /** @param {string} url @returns {Promise<THREE.Mesh>} */
  async _loadMesh(url) {
    if (!this.coloured.has(url)) return super._loadMesh(url);
    let gltf;
    try {
      gltf = await this.loader.parseAsync(await this.fetchBuffer(url), '');
    } catch (err) {
      throw new MeshLoadError(`could not load the strain map: ${err instanceof Error ? err.message : err}`);
    }
    /** @type {THREE.BufferGeometry|null} */
    let geometry = null;
    gltf.scene.traverse((/** @type {*} */ obj) => {
      if (obj.isMesh && !geometry) geometry = obj.geometry;
      else if (obj.isMesh) obj.geometry.dispose();
      if (obj.material) [].concat(obj.material).forEach((/** @type {THREE.Material} */ m) => m.dispose());
    });
    if (!geometry) throw new MeshLoadError('the strain map contains no mesh');
    const g = /** @type {THREE.BufferGeometry} */ (geometry);
    const colour = g.getAttribute('color');
    if (!colour) throw new MeshLoadError('the strain map has no face colours');
    // the server writes the colormap's sRGB values; three.js lights in linear space, so convert them once
    const c = new THREE.Color();
    const linear = new Float32Array(colour.count * 3);
    for (let i = 0; i < colour.count; i++) {
      c.setRGB(colour.getX(i), colour.getY(i), colour.getZ(i), THREE.SRGBColorSpace);
      linear[3 * i] = c.r; linear[3 * i + 1] = c.g; linear[3 * i + 2] = c.b;
    }
    g.setAttribute('color', new THREE.BufferAttribute(linear, 3));
    if (g.getAttribute('uv')) g.deleteAttribute('uv');
    const material = new THREE.MeshPhongMaterial({
      color: 0xffffff, vertexColors: true, specular: 0x111111, shininess: 20, flatShading: true, side: THREE.DoubleSide,
    });
    return new THREE.Mesh(g, material);
  }
}
