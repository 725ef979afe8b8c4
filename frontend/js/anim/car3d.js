// A 3D view of the car on its road (three.js, vendored as an ES module, loaded only when opened):
// the body rolls, pitches and heaves, the front wheels steer, every wheel spins and is coloured by
// how hard its tyre works (longitudinal slip where the run has it, else lateral force over load),
// the road is the run's route with its split-friction patch (or a plain ground with the path), and
// the camera follows from behind. Driven by the same player as the 2D drawing.
//
// Reads the animation's dataset by series name: x, y (m), heading (rad); optional roll_angle and
// pitch_angle (deg, + = left side up / nose down), heave (m), road_wheel_angle_fl/fr (deg),
// slip_<w> (-) or lateral_force_<w> with normal_force_<w> (N), w_<w> (rad/s) or speed (m/s).
// Options as car-route's: route_dataset, route_x, route_y, patch_dataset, length, width, wheelbase, track.
//
// Roll and pitch are drawn as simulated (a few degrees read well at true size). Heave is a fraction of
// a millimetre in the handling car (it has no jacking forces: see labs/texts/handling-linear.md): at
// true size it would not show, so it is drawn times the largest 1-2-5 factor up to x100 that keeps the
// run's largest heave within HEAVE_DRAWN, and the caption says the factor (as the 2D roll drawing says
// its own). Below HEAVE_VISIBLE it is not drawn at all (x100 would still be under a centimetre) and
// the caption says how small it was. A run without a body motion (the AWD car is planar: no roll,
// pitch or heave) is drawn level, and the caption says which motions are shown.
import { maxAbs } from "./index.js";

const WHEELS = ["fl", "fr", "rl", "rr"];
const HEAVE_DRAWN = 0.08; // m
const HEAVE_FACTORS = [1, 2, 5, 10, 20, 50, 100];
const HEAVE_VISIBLE = 1e-4; // m

/** The drawing's factor for a heave history: the largest 1-2-5 step that keeps it within HEAVE_DRAWN. */
export function heaveFactor(values) {
  const m = values ? maxAbs(values) : 0;
  if (!(m >= HEAVE_VISIBLE)) return 0;
  return HEAVE_FACTORS.filter((f) => f * m <= HEAVE_DRAWN).pop() || 1;
}

/** What the 3D view shows of the body, in words (its legend). */
export function bodyCaption({ roll, pitch, heave, heaveFactor: k, heaveMax }) {
  const angles = [roll && "roll", pitch && "pitch"].filter(Boolean);
  if (!angles.length && !heave) {
    return "the body is drawn level: this model is planar (no roll, pitch or heave), so the path, heading, steering and wheel spin are what moves";
  }
  const parts = [];
  if (angles.length) parts.push(`the body's ${angles.join(" and ")} as simulated (not exaggerated)`);
  const mm = `${(heaveMax * 1000).toPrecision(2)} mm`;
  if (heave && k > 1) parts.push(`its heave (+ = up) drawn ×${k} (at most ${mm})`);
  else if (heave && k === 1) parts.push("its heave (+ = up) as simulated");
  else if (heave) parts.push(`its heave too small to draw (at most ${mm})`);
  const missing = [!roll && "roll", !pitch && "pitch", !heave && "heave"].filter(Boolean);
  if (missing.length) parts.push(`no ${missing.join(" or ")} (not in this model)`);
  return parts.join(", ");
}

function series(ds, name) {
  if (!ds) return null;
  if (ds.x && ds.x.name === name) return ds.x.values;
  const s = (ds.series || []).find((x) => x.name === name);
  return s ? s.values.map((v) => (v === null ? NaN : v)) : null;
}

const fin = (v, d = 0) => (Number.isFinite(v) ? v : d);

/** Work of a tyre 0..1 -> green .. red. */
function workColour(THREE, a) {
  const k = Math.max(0, Math.min(1, a));
  return new THREE.Color().setRGB((43 + k * (224 - 43)) / 255, (138 + k * (49 - 138)) / 255, (62 + k * (49 - 62)) / 255, THREE.SRGBColorSpace);
}

/** createCar3d(host, ctx) -> Promise<{draw(i), destroy()}>. */
export async function createCar3d(host, ctx) {
  const THREE = await import("../../vendor/three/three.module.js");
  const { times, options = {} } = ctx;
  const ds = ctx.dataset;
  const datasets = ctx.datasets || [];
  const X = series(ds, "x") || [];
  const Y = series(ds, "y") || [];
  const PSI = series(ds, "heading") || series(ds, "yaw") || [];
  const ROLL = series(ds, "roll_angle");
  const PITCH = series(ds, "pitch_angle");
  const HEAVE = series(ds, "heave");
  const heaveK = heaveFactor(HEAVE);
  const STEER = ["fl", "fr"].map((w) => series(ds, `road_wheel_angle_${w}`));
  const SLIP = WHEELS.map((w) => series(ds, `slip_${w}`));
  const FY = WHEELS.map((w) => series(ds, `lateral_force_${w}`));
  const FZ = WHEELS.map((w) => series(ds, `normal_force_${w}`));
  const OMEGA = WHEELS.map((w) => series(ds, `w_${w}`));
  const SPEED = series(ds, "speed");
  const L = Number(options.length) || 4.4;
  const Wd = Number(options.width) || 1.8;
  const wb = Number(options.wheelbase) || (ds.meta && ds.meta.wheelbase) || 2.65;
  const track = Number(options.track) || (ds.meta && ds.meta.track) || 1.55;
  const r = 0.31;
  const n = times.length;

  // wheel spin angles: from the wheel speeds, else from the car's speed (rolling without slip)
  const spin = WHEELS.map((w, k) => {
    const out = new Float64Array(n);
    for (let i = 1; i < n; i++) {
      const om = OMEGA[k] ? fin(OMEGA[k][i]) : SPEED ? fin(SPEED[i]) / r : 0;
      out[i] = out[i - 1] + om * (times[i] - times[i - 1]);
    }
    return out;
  });
  const work = (k, i) => {
    if (SLIP[k]) return Math.abs(fin(SLIP[k][i])) / 0.1;
    if (FY[k] && FZ[k]) return Math.abs(fin(FY[k][i])) / Math.max(1, fin(FZ[k][i], 1));
    return 0;
  };

  const canvas = document.createElement("canvas");
  canvas.className = "anim-canvas anim-3d";
  canvas.setAttribute("role", "img");
  canvas.setAttribute("aria-label", "The car on its road in 3D, seen from behind");
  host.append(canvas);
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(Math.min(2, window.devicePixelRatio || 1));
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xcfe3f5);
  scene.fog = new THREE.Fog(0xcfe3f5, 60, 220);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x6b7f5e, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(30, 60, 20);
  scene.add(sun);
  const camera = new THREE.PerspectiveCamera(50, 2, 0.1, 600);

  // world (x, y) -> three (x, 0, -y): y up in three, so the road is the x-z plane
  const grass = new THREE.Mesh(new THREE.PlaneGeometry(800, 800), new THREE.MeshLambertMaterial({ color: 0x9fbf8a }));
  grass.rotation.x = -Math.PI / 2;
  scene.add(grass);
  const grid = new THREE.GridHelper(400, 80, 0x7f9f6e, 0x8fb07c);
  grid.position.y = 0.005;
  scene.add(grid);

  // the road: the route as a 7 m ribbon, the patch's two halves in their friction's colour
  const routeDs = datasets.find((d) => d.name === (options.route_dataset || "route"));
  const rx = series(routeDs, options.route_x || "route_x");
  const ry = series(routeDs, options.route_y || "route_y");
  const rs = routeDs ? routeDs.x.values : null;
  const patchDs = datasets.find((d) => d.name === (options.patch_dataset || "patch"));
  const patch = patchDs ? { s0: patchDs.x.values[0], s1: patchDs.x.values[1],
    muL: fin((series(patchDs, "mu_left") || [NaN])[0], 1), muR: fin((series(patchDs, "mu_right") || [NaN])[0], 1) } : null;
  function ribbon(px, py, from, to, offset, half, colour, lift) {
    const pos = [];
    for (let k = from; k < to; k++) {
      const k2 = Math.min(px.length - 1, k + 1);
      const k1 = Math.max(0, k2 - 1);
      const hx = px[k2] - px[k1];
      const hy = py[k2] - py[k1];
      const m = Math.hypot(hx, hy) || 1;
      const nx = -hy / m;
      const ny = hx / m;
      const cx = px[k] + nx * offset;
      const cy = py[k] + ny * offset;
      pos.push(cx + nx * half, lift, -(cy + ny * half), cx - nx * half, lift, -(cy - ny * half));
    }
    if (pos.length < 12) return null;
    const geo = new THREE.BufferGeometry();
    geo.setAttribute("position", new THREE.Float32BufferAttribute(pos, 3));
    const idx = [];
    for (let k = 0; k + 1 < pos.length / 6; k++) idx.push(2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 1, 2 * k + 3, 2 * k + 2);
    geo.setIndex(idx);
    geo.computeVertexNormals();
    const mesh = new THREE.Mesh(geo, new THREE.MeshLambertMaterial({ color: colour, side: THREE.DoubleSide }));
    scene.add(mesh);
    return mesh;
  }
  const muColour = (mu) => new THREE.Color().lerpColors(new THREE.Color(0xd0ebff), new THREE.Color(0x495057), Math.max(0, Math.min(1, mu)));
  if (rx && ry && rx.length > 1) {
    ribbon(rx, ry, 0, rx.length, 0, 3.5, 0x5b6470, 0.01);
    if (patch && rs) {
      const a = rs.findIndex((s) => s >= patch.s0);
      let b = rs.findIndex((s) => s > patch.s1);
      if (b < 0) b = rs.length;
      if (a >= 0 && b > a + 1) {
        ribbon(rx, ry, a, b, 1.75, 1.75, muColour(patch.muL), 0.02); // left half of the lane
        ribbon(rx, ry, a, b, -1.75, 1.75, muColour(patch.muR), 0.02);
      }
    }
  } else if (X.length > 1) {
    ribbon(X, Y, 0, X.length, 0, 1.2, 0x868e96, 0.01); // no route: the path driven
  }

  // the car: yaw on the group, roll / pitch / heave on the body, steer and spin on the wheels
  const car = new THREE.Group();
  scene.add(car);
  const body = new THREE.Group();
  car.add(body);
  const paint = new THREE.MeshLambertMaterial({ color: 0x1f5fa8 });
  const lower = new THREE.Mesh(new THREE.BoxGeometry(L, 0.55, Wd), paint);
  lower.position.set(0, 0.62, 0);
  const cabin = new THREE.Mesh(new THREE.BoxGeometry(L * 0.5, 0.45, Wd * 0.86), new THREE.MeshLambertMaterial({ color: 0x9ec5fe }));
  cabin.position.set(-L * 0.08, 1.1, 0);
  body.add(lower, cabin);
  const front = wb * 0.42;
  const axle = [front, front, front - wb, front - wb];
  const side = [1, -1, 1, -1]; // left, right (left = -z in three)
  const wheels = WHEELS.map((w, k) => {
    const pivot = new THREE.Group();
    pivot.position.set(axle[k], r, -side[k] * track / 2);
    const tyreMat = new THREE.MeshLambertMaterial({ color: 0x2b8a3e });
    const geo = new THREE.CylinderGeometry(r, r, 0.22, 24);
    geo.rotateX(Math.PI / 2);
    const tyre = new THREE.Mesh(geo, tyreMat);
    const spoke = new THREE.Mesh(new THREE.BoxGeometry(2 * r * 0.9, 0.08, 0.24), new THREE.MeshLambertMaterial({ color: 0xf1f3f5 }));
    const spinner = new THREE.Group();
    spinner.add(tyre, spoke);
    pivot.add(spinner);
    car.add(pivot);
    return { pivot, spinner, tyreMat };
  });

  let index = 0;
  function fit() {
    const w = Math.max(200, canvas.clientWidth);
    const hgt = Math.max(150, canvas.clientHeight);
    renderer.setSize(w, hgt, false);
    camera.aspect = w / hgt;
    camera.updateProjectionMatrix();
  }
  const deg = Math.PI / 180;
  function draw(i) {
    index = Math.max(0, Math.min(n - 1, i));
    i = index;
    const x = fin(X[i]);
    const y = fin(Y[i]);
    const psi = fin(PSI[i]);
    car.position.set(x, 0, -y);
    // the ground goes with the car (a route may lie kilometres from the origin), on whole grid cells
    // so the grid lines stay put under the car
    grass.position.set(Math.round(x / 5) * 5, 0, -Math.round(y / 5) * 5);
    grid.position.set(grass.position.x, 0.005, grass.position.z);
    car.rotation.y = psi;
    body.rotation.x = ROLL ? fin(ROLL[i]) * deg : 0;
    body.rotation.z = PITCH ? -fin(PITCH[i]) * deg : 0;
    body.position.y = HEAVE ? heaveK * fin(HEAVE[i]) : 0;
    wheels.forEach((wh, k) => {
      wh.pivot.rotation.y = k < 2 && STEER[k] ? fin(STEER[k][i]) * deg : 0;
      wh.spinner.rotation.z = -spin[k][i];
      wh.tyreMat.color.copy(workColour(THREE, work(k, i)));
    });
    // follow camera: behind and above the car, looking a little ahead of it
    const back = 10;
    camera.position.set(x - Math.cos(psi) * back, 4.2, -(y - Math.sin(psi) * back));
    camera.lookAt(x + Math.cos(psi) * 4, 0.8, -(y + Math.sin(psi) * 4));
    renderer.render(scene, camera);
    host.dataset.frame = String(i);
    host.dataset.bodyLift = body.position.y.toFixed(5); // m as drawn (tests: the body moves vertically)
  }
  const ro = new ResizeObserver(() => { fit(); draw(index); });
  ro.observe(canvas);
  fit();
  draw(0);
  const patchText = patch ? ", the split-friction patch's halves lighter where the friction is lower" : "";
  const caption = `3D: the car from behind, the camera following it; ${bodyCaption({ roll: !!ROLL, pitch: !!PITCH, heave: !!HEAVE,
    heaveFactor: heaveK, heaveMax: HEAVE ? maxAbs(HEAVE) : 0 })}; wheels coloured by how hard each tyre works (green grip, red slip)${patchText}.`;
  return {
    draw,
    canvas,
    caption,
    destroy() {
      ro.disconnect();
      renderer.dispose();
      scene.traverse((o) => { if (o.geometry) o.geometry.dispose(); if (o.material) o.material.dispose(); });
    },
  };
}
