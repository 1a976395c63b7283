/**
 * Can this browser and window run the study? WebGL 2 (three.js 0.187 needs it) and a minimum window size.
 * One job: answer with a message a participant can act on.
 * @module capabilities
 */

/**
 * @param {Document} [doc]
 * @returns {{ok: boolean, message: string}}
 */
export function checkWebGL(doc = document) {
  try {
    const canvas = doc.createElement('canvas');
    const gl = canvas.getContext('webgl2');
    if (gl) {
      const lose = gl.getExtension('WEBGL_lose_context');
      if (lose) lose.loseContext();
      return { ok: true, message: '' };
    }
  } catch {
    /* fall through */
  }
  return {
    ok: false,
    message: 'Your browser cannot show 3D graphics (WebGL 2 is not available), which this study needs. '
      + 'Please switch on hardware acceleration in your browser settings, or open this page in a recent '
      + 'Chrome, Firefox, Edge or Safari on a desktop or laptop computer.',
  };
}

/**
 * @param {{width: number, height: number}} size the window's inner size, css px
 * @param {{width: number, height: number}} min
 * @returns {{ok: boolean, message: string}}
 */
export function checkWindowSize(size, min) {
  if (size.width >= min.width && size.height >= min.height) return { ok: true, message: '' };
  return {
    ok: false,
    message: `Your browser window is too small for this study: it is ${Math.round(size.width)} × ${Math.round(size.height)} `
      + `pixels and the study needs at least ${min.width} × ${min.height}. Please maximise the window, or zoom the `
      + 'page out (Ctrl and minus), or use a larger screen. The study continues as soon as the window is large enough.',
  };
}

/** @type {boolean|null} */
let softwareCache = null;

/**
 * Whether WebGL runs on the CPU (SwiftShader, llvmpipe, Microsoft Basic Render): a browser with hardware
 * acceleration off, or a test machine. The viewer then skips antialiasing and high-DPI rendering.
 * @returns {boolean}
 */
export function isSoftwareRenderer() {
  if (softwareCache !== null) return softwareCache;
  softwareCache = false;
  try {
    const gl = document.createElement('canvas').getContext('webgl2');
    if (gl) {
      const info = gl.getExtension('WEBGL_debug_renderer_info');
      const name = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
      softwareCache = /swiftshader|llvmpipe|softpipe|software|basic render/i.test(name);
      gl.getExtension('WEBGL_lose_context')?.loseContext();
    }
  } catch {
    /* keep false */
  }
  return softwareCache;
}
