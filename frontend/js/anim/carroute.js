// "car-route": a car seen from above driving along a route (any curved path, not a straight road),
// with a split-friction patch drawn on the route, the wheels coloured by their slip and a bar per
// wheel showing its drive torque (forward green, braking/backward grey).
//
// Roles: x, y (m), heading (rad), speed (km/h or m/s, shown as given), coupling_torque (N m),
//   slip_fl/slip_fr/slip_rl/slip_rr (-), torque_fl/torque_fr/torque_rl/torque_rr (N m).
// Options: route_dataset, route_x, route_y (a dataset of the run holding the route's polyline),
//   patch_dataset (a dataset with patch_x, patch_y, patch_heading at the patch's two ends and the
//   station of each end as x; mu_left, mu_right), length, width, wheelbase, track (m), view (m across,
//   default 28: the car about a sixth of the view). The view follows the car; the whole route is an
//   inset with the car on it; the numbers and the colour legend are text under the drawing (never
//   over the car). The moment the car reaches the patch is an event the player can jump to.
import { autoCanvas, pick, maxAbs } from "./index.js";
import { fmt } from "../format.js";
import { h, append } from "../dom.js";

function finite(v, d = 0) { return Number.isFinite(v) ? v : d; }

function seriesOf(ds, name) {
  if (!ds) return null;
  if (ds.x && ds.x.name === name) return ds.x.values;
  const s = (ds.series || []).find((x) => x.name === name);
  return s ? s.values.map((v) => (v === null ? NaN : v)) : null;
}

// Slip 0 -> green, 0.1 and more -> red (|slip| of a tyre near its peak is about 0.1).
function slipColour(slip) {
  const a = Math.min(1, Math.abs(finite(slip)) / 0.1);
  const r = Math.round(43 + a * (224 - 43));
  const g = Math.round(138 + a * (49 - 138));
  const b = Math.round(62 + a * (49 - 62));
  return `rgb(${r},${g},${b})`;
}

export function carRoute(host, ctx) {
  const { times, roles, options } = ctx;
  const datasets = ctx.datasets || [];
  const surface = autoCanvas(host, "The car from above on its route");
  const X = pick(roles, "x");
  const Y = pick(roles, "y");
  const PSI = pick(roles, "heading", "yaw");
  const SPEED = pick(roles, "speed");
  const TC = pick(roles, "coupling_torque");
  const wheels = ["fl", "fr", "rl", "rr"];
  const slips = wheels.map((w) => pick(roles, `slip_${w}`));
  const torques = wheels.map((w) => pick(roles, `torque_${w}`));
  const tMax = Math.max(1, ...torques.map((s) => (s ? maxAbs(s.values) : 0)));
  const routeDs = datasets.find((d) => d.name === (options.route_dataset || "route"));
  const rx = seriesOf(routeDs, options.route_x || "route_x") || [];
  const ry = seriesOf(routeDs, options.route_y || "route_y") || [];
  const routeS = routeDs ? routeDs.x.values : [];
  const patchDs = datasets.find((d) => d.name === (options.patch_dataset || "patch"));
  const patch = patchDs ? {
    s0: patchDs.x.values[0], s1: patchDs.x.values[1],
    muL: finite((seriesOf(patchDs, "mu_left") || [NaN])[0], NaN), muR: finite((seriesOf(patchDs, "mu_right") || [NaN])[0], NaN),
  } : null;
  const L = Number(options.length) || 4.4;
  const Wd = Number(options.width) || 1.8;
  const wb = Number(options.wheelbase) || 2.65;
  const track = Number(options.track) || 1.55;
  const view = Number(options.view) || 28;
  const laneW = 3.5;
  const n = times.length;
  let index = 0;

  // the patch's stretch of route as two bands (left and right half of the lane)
  function patchBands() {
    if (!patch || !routeS.length) return null;
    const left = []; const right = [];
    for (let k = 0; k < routeS.length; k++) {
      if (routeS[k] < patch.s0 || routeS[k] > patch.s1) continue;
      const k2 = Math.min(routeS.length - 1, k + 1); const k1 = Math.max(0, k2 - 1);
      const hx = rx[k2] - rx[k1]; const hy = ry[k2] - ry[k1];
      const norm = Math.hypot(hx, hy) || 1;
      const nx = -hy / norm; const ny = hx / norm;
      left.push([rx[k], ry[k], nx, ny]);
      right.push([rx[k], ry[k], nx, ny]);
    }
    return left.length > 1 ? { left, right } : null;
  }
  const bands = patchBands();

  function muColour(mu) {
    if (!Number.isFinite(mu)) return "rgba(116,192,252,0.6)";
    const a = Math.max(0, Math.min(1, (1 - mu) / 0.9)); // low friction: light blue (ice)
    return `rgba(${Math.round(90 - 30 * a)},${Math.round(100 + 90 * a)},${Math.round(110 + 140 * a)},${0.35 + 0.5 * a})`;
  }

  function draw(i) {
    index = Math.max(0, Math.min(n - 1, i));
    i = index;
    const g = surface.ctx;
    const W = surface.width;
    const H = surface.height;
    const cx = finite(X && X.values[i]);
    const cy = finite(Y && Y.values[i]);
    const scale = Math.min(W, H * 1.4) / view;
    const toPx = (x, y) => [W / 2 + (x - cx) * scale, H / 2 - (y - cy) * scale];
    g.clearRect(0, 0, W, H);
    g.fillStyle = "#dfe9d8";
    g.fillRect(0, 0, W, H);
    // route: a grey lane along the polyline (only the part near the car is drawn)
    const near = view * 1.2;
    g.strokeStyle = "#5b6470"; g.lineWidth = laneW * scale; g.lineJoin = "round"; g.lineCap = "round";
    g.beginPath();
    let pen = false;
    for (let k = 0; k < rx.length; k++) {
      if (Math.abs(rx[k] - cx) > near || Math.abs(ry[k] - cy) > near) { pen = false; continue; }
      const [px, py] = toPx(rx[k], ry[k]);
      if (!pen) { g.moveTo(px, py); pen = true; } else g.lineTo(px, py);
    }
    g.stroke();
    // split-friction patch: left and right half of the lane in their own colours
    if (bands) {
      for (const [side, pts, mu] of [["left", bands.left, patch.muL], ["right", bands.right, patch.muR]]) {
        const sign = side === "left" ? 1 : -1;
        g.strokeStyle = muColour(mu); g.lineWidth = (laneW / 2) * scale; g.lineCap = "butt";
        g.beginPath();
        pts.forEach(([x, y, nx, ny], k) => {
          const [px, py] = toPx(x + sign * nx * laneW / 4, y + sign * ny * laneW / 4);
          if (k === 0) g.moveTo(px, py); else g.lineTo(px, py);
        });
        g.stroke();
      }
    }
    // path driven so far (the last 40 s)
    g.strokeStyle = "#ffd43b"; g.lineWidth = 2; g.lineCap = "round";
    g.beginPath();
    let first = true;
    const tFrom = times[i] - 40;
    for (let k = Math.max(0, i - 4000); k <= i; k++) {
      if (times[k] < tFrom) continue;
      const [px, py] = toPx(finite(X && X.values[k]), finite(Y && Y.values[k]));
      if (first) { g.moveTo(px, py); first = false; } else g.lineTo(px, py);
    }
    g.stroke();
    // the car
    const psi = PSI ? finite(PSI.values[i]) : 0;
    g.save();
    g.translate(W / 2, H / 2);
    g.rotate(-psi);
    g.scale(scale, scale);
    g.fillStyle = "rgba(31, 95, 168, 0.85)"; g.strokeStyle = "#0b3d6b"; g.lineWidth = 0.06;
    g.fillRect(-L / 2 + 0.2, -Wd / 2 + 0.15, L, Wd - 0.3);
    g.strokeRect(-L / 2 + 0.2, -Wd / 2 + 0.15, L, Wd - 0.3);
    const ax = [wb * 0.42, wb * 0.42, -wb * 0.58, -wb * 0.58];
    const ay = [track / 2, -track / 2, track / 2, -track / 2];
    for (let k = 0; k < 4; k++) {
      const slip = slips[k] ? slips[k].values[i] : 0;
      g.save();
      g.translate(ax[k], ay[k]);
      g.fillStyle = slipColour(slip); g.strokeStyle = "#212529"; g.lineWidth = 0.05;
      g.fillRect(-0.32, -0.11, 0.64, 0.22); g.strokeRect(-0.32, -0.11, 0.64, 0.22);
      // drive torque: a bar along the wheel, forward for driving
      const tq = torques[k] ? finite(torques[k].values[i]) : 0;
      const len = 1.4 * tq / tMax;
      g.fillStyle = tq >= 0 ? "#2b8a3e" : "#868e96";
      g.fillRect(Math.min(0, len), (k % 2 === 0 ? 0.18 : -0.28), Math.abs(len), 0.1);
      g.restore();
    }
    g.restore();
    drawInset(g, W, H, cx, cy);
    readout.speed.textContent = SPEED ? `${fmt(SPEED.values[i], 3)} ${SPEED.unit || ""}` : "–";
    readout.coupling.textContent = TC ? `${fmt(TC.values[i], 3)} N·m` : "–";
    wheels.forEach((w, k) => {
      readout[w].textContent = `${fmt(torques[k] ? torques[k].values[i] : NaN, 3)} N·m, slip ${fmt(slips[k] ? slips[k].values[i] : NaN, 2)}`;
      readout[`${w}-dot`].style.background = slipColour(slips[k] ? slips[k].values[i] : 0);
    });
    const maxSlip = Math.max(...slips.map((s) => Math.abs(finite(s ? s.values[i] : 0))));
    surface.canvas.setAttribute("aria-label", `The car on its route at t = ${fmt(times[i], 3)} s, largest wheel slip ${fmt(maxSlip, 2)}`);
    host.dataset.maxSlip = String(maxSlip);
  }
  // the whole route, small, in the top right corner, with the patch and the car on it
  let bounds = null;
  for (let k = 0; k < rx.length; k++) {
    if (!Number.isFinite(rx[k]) || !Number.isFinite(ry[k])) continue;
    bounds = bounds ? [Math.min(bounds[0], rx[k]), Math.min(bounds[1], ry[k]), Math.max(bounds[2], rx[k]), Math.max(bounds[3], ry[k])]
      : [rx[k], ry[k], rx[k], ry[k]];
  }
  function drawInset(g, W, H, cx, cy) {
    if (!bounds) return;
    const bw = Math.min(150, W * 0.28);
    const bh = Math.min(110, H * 0.34);
    const x0 = W - bw - 8;
    const y0 = 8;
    const sc = Math.min((bw - 12) / Math.max(1, bounds[2] - bounds[0]), (bh - 12) / Math.max(1, bounds[3] - bounds[1]));
    const ox = x0 + (bw - sc * (bounds[2] - bounds[0])) / 2;
    const oy = y0 + (bh + sc * (bounds[3] - bounds[1])) / 2;
    const at = (x, y) => [ox + (x - bounds[0]) * sc, oy - (y - bounds[1]) * sc];
    g.fillStyle = "rgba(255,255,255,0.9)"; g.strokeStyle = "#8a96a3"; g.lineWidth = 1;
    g.fillRect(x0, y0, bw, bh); g.strokeRect(x0, y0, bw, bh);
    g.strokeStyle = "#5b6470"; g.lineWidth = 1.5; g.beginPath();
    for (let k = 0; k < rx.length; k += Math.max(1, Math.floor(rx.length / 600))) {
      const [px, py] = at(rx[k], ry[k]);
      if (k === 0) g.moveTo(px, py); else g.lineTo(px, py);
    }
    g.stroke();
    if (bands) {
      g.strokeStyle = "#1c7ed6"; g.lineWidth = 4; g.beginPath();
      bands.left.forEach(([x, y], k) => { const [px, py] = at(x, y); if (k === 0) g.moveTo(px, py); else g.lineTo(px, py); });
      g.stroke();
    }
    const [px, py] = at(cx, cy);
    g.fillStyle = "#d9480f"; g.beginPath(); g.arc(px, py, 4, 0, 2 * Math.PI); g.fill();
  }
  // numbers and legend as text under the drawing
  const readout = {};
  const item = (key, label) => {
    readout[key] = h("span.num");
    return h("div", h("dt", label), h("dd", readout[key]));
  };
  const wheelItem = (w) => {
    readout[w] = h("span.num");
    readout[`${w}-dot`] = h("span.swatch", { "aria-hidden": "true" });
    return h("div", h("dt", readout[`${w}-dot`], ` ${w.toUpperCase()}`), h("dd", readout[w]));
  };
  append(host, h("dl.anim-readout", { dataset: { testid: "anim-readout" } }, item("speed", "speed"), item("coupling", "coupling torque"),
    wheels.map(wheelItem)),
  h("p.anim-legend", { dataset: { testid: "anim-legend" } },
    h("span.swatch.ramp", { "aria-hidden": "true" }), " wheel colour: green grip (slip 0) to red (|slip| ≥ 0.1); ",
    h("span.swatch", { style: { background: "#2b8a3e" }, "aria-hidden": "true" }), " drive torque, ",
    h("span.swatch", { style: { background: "#868e96" }, "aria-hidden": "true" }), " braking torque",
    patch ? [" · ", h("span.swatch", { style: { background: muColour(patch.muL) }, "aria-hidden": "true" }), h("span.swatch", { style: { background: muColour(patch.muR) }, "aria-hidden": "true" }),
      ` split-friction patch: μ left ${fmt(patch.muL, 2)}, right ${fmt(patch.muR, 2)} (blue in the route inset)`] : null));
  // the event: the car reaching the patch (nearest to the patch's first point)
  const events = [];
  if (bands && X && Y) {
    const [px, py] = bands.left[0];
    let best = 0;
    let bestD = Infinity;
    for (let k = 0; k < n; k++) {
      const d = (X.values[k] - px) ** 2 + (Y.values[k] - py) ** 2;
      if (d < bestD) { bestD = d; best = k; }
    }
    if (bestD < 25) events.push({ label: "split-friction patch", t: times[best] });
  }
  surface.onResize(() => draw(index));
  draw(0);
  return { draw, events, destroy: () => surface.destroy() };
}
