// Whether this browser draws WebGL: asked before three.js is loaded (the 3D view is offered, or the
// page says why not).
export function webglAvailable() {
  try {
    const c = document.createElement("canvas");
    return !!(c.getContext("webgl2") || c.getContext("webgl"));
  } catch { return false; }
}
