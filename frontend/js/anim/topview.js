// "vehicle-topview": the vehicle seen from above on its road, following x, y and yaw, with the
// path driven so far, friction patches, and wheels drawn red while their lock signal is 1.
//
// Roles: x, y (m), yaw (rad), optional steer (rad), speed (m/s), and lock signals named
//   lock_fl/lock_fr/lock_rl/lock_rr, lock_front/lock_rear, or lock_<k> (axle k, 1 = front);
//   "wheel_locked_front" / "locked_rear" spellings work too.
// Options: length, width, wheelbase (m), axles: [x of each axle from the centre, m, front first],
//   track (m), road_width (m), friction_patches: [{x0, x1, y0, y1, mu, label}].
import { autoCanvas, pick } from "./index.js";
import { fmt } from "../format.js";

function finite(v, d = 0) { return Number.isFinite(v) ? v : d; }

function wheelLocks(roles, nAxles) {
  // -> [{axle, side ("l"|"r"|null), values}]
  const out = [];
  const lockRoles = Object.entries(roles).filter(([k]) => /lock/.test(k));
  lockRoles.forEach(([k, s], order) => {
    const key = k.replace(/^(wheels?_)?lock(ed|s)?_?/, "");
    let axle = null;
    let side = null;
    const m = key.match(/^(f|r)(l|r)$/);
    if (m) { axle = m[1] === "f" ? 0 : nAxles - 1; side = m[2]; }
    else if (/^(front|steer|f)$/.test(key)) axle = 0;
    else if (/^(rear|drive|r)$/.test(key)) axle = nAxles - 1;
    else if (/^(axle_?)?\d+$/.test(key)) axle = Math.min(nAxles - 1, Number(key.replace(/\D/g, "")) - 1);
    else axle = Math.min(nAxles - 1, order);
    out.push({ axle, side, values: s.values });
  });
  return out;
}

export function vehicleTopview(host, ctx) {
  const { times, roles, options } = ctx;
  const surface = autoCanvas(host, "Top view of the vehicle on the road");
  const X = pick(roles, "x", "position_x");
  const Y = pick(roles, "y", "position_y");
  const PSI = pick(roles, "yaw", "psi", "heading");
  const STEER = pick(roles, "steer", "delta", "steering_angle");
  const SPEED = pick(roles, "speed", "vehicle_speed", "v");
  const n = times.length;
  const xs = X ? X.values : new Float64Array(n);
  const ys = Y ? Y.values : new Float64Array(n);
  const L = Number(options.length) || 10;
  const Wd = Number(options.width) || 2.5;
  const wb = Number(options.wheelbase) || L * 0.55;
  const axles = Array.isArray(options.axles) && options.axles.length ? options.axles.map(Number) : [wb / 2, -wb / 2];
  const track = Number(options.track) || Wd * 0.8;
  const roadW = Number(options.road_width) || 7;
  const patches = Array.isArray(options.friction_patches) ? options.friction_patches : [];
  const locks = wheelLocks(roles, axles.length);
  let xmin = Infinity; let xmax = -Infinity; let ymin = Infinity; let ymax = -Infinity;
  for (let i = 0; i < n; i++) {
    xmin = Math.min(xmin, finite(xs[i])); xmax = Math.max(xmax, finite(xs[i]));
    ymin = Math.min(ymin, finite(ys[i])); ymax = Math.max(ymax, finite(ys[i]));
  }
  if (!Number.isFinite(xmin)) { xmin = 0; xmax = 1; ymin = 0; ymax = 0; }
  let index = 0;
  const isLocked = (k, side, i) => locks.some((lk) => lk.axle === k && (lk.side === null || lk.side === side) && finite(lk.values[i]) >= 0.5);

  function draw(i) {
    index = i;
    const g = surface.ctx;
    const W = surface.width;
    const H = surface.height;
    // Fit the whole path (plus the vehicle) when it is short, else follow the vehicle.
    const spanX = xmax - xmin + L * 2;
    const spanY = Math.max(ymax - ymin + L * 2, roadW * 1.6);
    let scale = Math.min(W / spanX, H / spanY);
    const minScale = W / Math.max(L * 8, 40);
    let cx; let cy;
    if (scale < minScale) { scale = minScale; cx = finite(xs[i]); cy = finite(ys[i]); }
    else { cx = (xmin + xmax) / 2; cy = (ymin + ymax) / 2; }
    const toPx = (x, y) => [W / 2 + (x - cx) * scale, H / 2 - (y - cy) * scale];
    g.clearRect(0, 0, W, H);
    g.fillStyle = "#dfe9d8"; // grass
    g.fillRect(0, 0, W, H);
    // road band along x (straight road centred on y = 0 unless options say otherwise)
    const yc = Number(options.road_center_y) || 0;
    const [, ry0] = toPx(0, yc + roadW / 2);
    const [, ry1] = toPx(0, yc - roadW / 2);
    g.fillStyle = "#5b6470";
    g.fillRect(0, ry0, W, ry1 - ry0);
    // distance marks every 10 m
    const worldLeft = cx - W / 2 / scale;
    const worldRight = cx + W / 2 / scale;
    g.strokeStyle = "#f1f3f5"; g.lineWidth = 2; g.setLineDash([12, 12]);
    const [, midY] = toPx(0, yc);
    g.beginPath(); g.moveTo(0, midY); g.lineTo(W, midY); g.stroke();
    g.setLineDash([]);
    g.fillStyle = "#f1f3f5"; g.font = "11px system-ui, sans-serif"; g.textAlign = "center";
    const step = scale > 8 ? 10 : scale > 2 ? 50 : 100;
    for (let m = Math.ceil(worldLeft / step) * step; m <= worldRight; m += step) {
      const [px] = toPx(m, 0);
      g.fillStyle = "#f1f3f5";
      g.fillRect(px - 1, ry1 - 8, 2, 8);
      g.fillStyle = "#2f3a45";
      g.fillText(`${m} m`, px, ry1 + 14);
    }
    // friction patches
    for (const p of patches) {
      const [a, b] = toPx(Number(p.x0 ?? -1e4), Number(p.y1 ?? yc + roadW / 2));
      const [c, d] = toPx(Number(p.x1 ?? 1e4), Number(p.y0 ?? yc - roadW / 2));
      g.fillStyle = "rgba(116, 192, 252, 0.55)";
      g.fillRect(a, b, c - a, d - b);
      g.fillStyle = "#0b3d6b";
      g.textAlign = "left";
      g.fillText(p.label || (p.mu !== undefined ? `μ = ${fmt(Number(p.mu), 3)}` : "patch"), Math.max(a, 4) + 4, b + 14);
    }
    // path so far
    g.strokeStyle = "#ffd43b"; g.lineWidth = 2;
    g.beginPath();
    for (let k = 0; k <= i; k += Math.max(1, Math.floor(i / 800))) {
      const [px, py] = toPx(finite(xs[k]), finite(ys[k]));
      if (k === 0) g.moveTo(px, py); else g.lineTo(px, py);
    }
    const [ex, ey] = toPx(finite(xs[i]), finite(ys[i]));
    g.lineTo(ex, ey);
    g.stroke();
    // vehicle body
    const psi = PSI ? finite(PSI.values[i]) : 0;
    const steer = STEER ? finite(STEER.values[i]) : 0;
    g.save();
    g.translate(ex, ey);
    g.rotate(-psi);
    g.scale(scale, scale);
    // body first, wheels on top (outlined) so a locked wheel is never hidden under the body
    const wl = Math.min(1.1, L * 0.12);
    const ww = Math.min(0.45, Wd * 0.18);
    g.fillStyle = "rgba(31, 95, 168, 0.85)";
    g.strokeStyle = "#0b3d6b";
    g.lineWidth = 0.08;
    g.fillRect(-L / 2, -Wd / 2 + ww / 2, L, Wd - ww);
    g.strokeRect(-L / 2, -Wd / 2 + ww / 2, L, Wd - ww);
    g.fillStyle = "#e7f5ff"; // cab / front marker
    g.fillRect(L / 2 - Math.min(2, L * 0.2), -Wd / 2 + ww, Math.min(1.8, L * 0.18), Wd - 2 * ww);
    axles.forEach((ax, k) => {
      for (const side of ["l", "r"]) {
        const locked = isLocked(k, side, i);
        g.save();
        g.translate(ax, side === "l" ? track / 2 : -track / 2);
        if (k === 0) g.rotate(steer);
        g.fillStyle = locked ? "#e03131" : "#212529";
        g.strokeStyle = locked ? "#ffe3e3" : "#868e96";
        g.lineWidth = 0.06;
        g.fillRect(-wl / 2, -ww / 2, wl, ww);
        g.strokeRect(-wl / 2, -ww / 2, wl, ww);
        g.restore();
      }
    });
    g.restore();
    // readout
    g.fillStyle = "rgba(255,255,255,0.9)";
    g.fillRect(8, 8, 290, locks.length ? 62 : 46);
    g.fillStyle = "#1d2530"; g.textAlign = "left"; g.font = "12px system-ui, sans-serif";
    g.fillText(`x = ${fmt(finite(xs[i]), 4)} m, y = ${fmt(finite(ys[i]), 3)} m`, 16, 26);
    g.fillText(SPEED ? `speed ${fmt(SPEED.values[i], 3)} m/s (${fmt(finite(SPEED.values[i]) * 3.6, 3)} km/h), yaw ${fmt(psi * 180 / Math.PI, 2)}°` : `yaw ${fmt(psi * 180 / Math.PI, 2)}°`, 16, 44);
    if (locks.length) {
      const names = axles.length === 2 ? ["front", "rear"] : axles.map((_a, k) => `axle ${k + 1}`);
      const lockedAxles = names.filter((_n, k) => isLocked(k, "l", i) || isLocked(k, "r", i));
      g.fillStyle = lockedAxles.length ? "#e03131" : "#2b8a3e";
      g.fillText(lockedAxles.length ? `locked (red): ${lockedAxles.join(", ")} wheels` : "no wheel locked", 16, 62);
    }
    surface.canvas.setAttribute("aria-label", `Top view of the vehicle at t = ${fmt(times[i], 3)} s: ${locks.some((lk) => finite(lk.values[i]) >= 0.5) ? "a wheel is locked (red)" : "no wheel locked"}`);
    host.dataset.locked = String(locks.some((lk) => finite(lk.values[i]) >= 0.5));
  }
  surface.onResize(() => draw(index));
  draw(0);
  return { draw, destroy: () => surface.destroy() };
}
