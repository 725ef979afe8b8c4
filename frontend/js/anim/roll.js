// "vehicle-roll": a car seen from behind (body roll, the load on each wheel, the lateral
// acceleration) beside the same car seen from above (the front wheels' steer angles, the path).
//
// Roles: roll (+ = left side up), steer_fl, steer_fr (road-wheel angles, + = left), load_fl,
//   load_fr, load_rl, load_rr (tyre normal forces, N), optional lateral_acceleration (m/s^2),
//   speed (m/s), x, y (m), yaw (rad).
// Options: angle_unit ("deg" or "rad", for roll and steer), track, wheelbase, cg_height (m; the
//   dataset's meta of the same names wins, so each run draws its own car),
//   roll_scale and steer_scale (drawing exaggeration; default 4 and 3, said in the readout).
// The numbers are text under the drawing (never over the car, never colliding on a phone).
import { autoCanvas, pick, maxAbs } from "./index.js";
import { fmt } from "../format.js";
import { h, append } from "../dom.js";

function finite(v, d = 0) { return Number.isFinite(v) ? v : d; }

export function vehicleRoll(host, ctx) {
  const { times, roles, options } = ctx;
  const surface = autoCanvas(host, "The car from behind and from above");
  const toRad = options.angle_unit === "deg" ? Math.PI / 180 : 1;
  const ROLL = pick(roles, "roll", "roll_angle");
  const SFL = pick(roles, "steer_fl", "steer", "delta");
  const SFR = pick(roles, "steer_fr", "steer", "delta");
  const LOADS = ["load_fl", "load_fr", "load_rl", "load_rr"].map((k) => roles[k] || null);
  const AY = pick(roles, "lateral_acceleration", "a_y");
  const SPEED = pick(roles, "speed", "v");
  const X = pick(roles, "x");
  const Y = pick(roles, "y");
  // the run's own geometry (dataset meta) wins over the experiment's defaults (options)
  const meta = (ctx.dataset && ctx.dataset.meta) || {};
  const track = Number(meta.track) || Number(options.track) || 1.5;
  const wb = Number(meta.wheelbase) || Number(options.wheelbase) || 2.6;
  const hcg = Number(meta.cg_height) || Number(options.cg_height) || 0.55;
  const rollScale = Number(options.roll_scale) || 4;
  const steerScale = Number(options.steer_scale) || 3;
  const loadMax = Math.max(1, ...LOADS.map((s) => (s ? maxAbs(s.values) : 0)));
  const ayMax = AY ? Math.max(0.5, maxAbs(AY.values)) : 1;
  let index = 0;
  const out = {};
  const item = (key, label) => { out[key] = h("span.num"); return h("div", h("dt", label), h("dd", out[key])); };
  append(host, h("dl.anim-readout", { dataset: { testid: "anim-readout" } },
    item("roll", "roll (left: from behind)"), item("ay", "lateral acceleration"), item("steer", "steer (right: from above)"),
    item("speed", "speed"), item("loadsLeft", "left tyre loads, front / rear"), item("loadsRight", "right tyre loads, front / rear")),
  h("p.anim-legend", h("span.swatch", { style: { background: "#ff922b" }, "aria-hidden": "true" }), " front and ",
    h("span.swatch", { style: { background: "#ffd43b" }, "aria-hidden": "true" }), " rear tyre load bars under each wheel; the yellow line is the path so far."));

  function rearView(g, x0, w, H, i) {
    const scale = Math.min(w / (track * 2.2), H / 2.4);
    const groundY = H * 0.78;
    const cx = x0 + w / 2;
    const phi = ROLL ? finite(ROLL.values[i]) * toRad : 0;
    // ground
    g.fillStyle = "#5b6470";
    g.fillRect(x0, groundY, w, H - groundY);
    // wheels with their load as a bar under each (rear wheels: the view is from behind)
    const rw = 0.31 * scale;
    for (const [side, k] of [[-1, 2], [1, 3]]) { // screen left = car's left (rear left), right = rear right
      const px = cx + side * (track / 2) * scale;
      g.fillStyle = "#212529";
      g.fillRect(px - 0.1 * scale, groundY - 2 * rw, 0.2 * scale, 2 * rw);
      const load = LOADS[k] ? finite(LOADS[k].values[i]) : 0; // rear wheel of this side
      const front = LOADS[k - 2] ? finite(LOADS[k - 2].values[i]) : 0; // front wheel of this side
      const room = H - groundY - 20;
      const barW = 0.2 * scale;
      g.fillStyle = "#ff922b"; // front
      g.fillRect(px - barW, groundY + 4, barW, room * Math.max(0, front) / loadMax);
      g.fillStyle = "#ffd43b"; // rear
      g.fillRect(px, groundY + 4, barW, room * Math.max(0, load) / loadMax);
      out[side < 0 ? "loadsLeft" : "loadsRight"].textContent = `${fmt(front / 1000, 3)} / ${fmt(load / 1000, 3)} kN`;
    }
    // body, rolled about the roll axis (drawn at a quarter of the CG height), exaggerated
    g.save();
    g.translate(cx, groundY - hcg * 0.25 * scale);
    g.rotate(phi * rollScale);
    g.fillStyle = "rgba(31, 95, 168, 0.88)";
    g.strokeStyle = "#0b3d6b"; g.lineWidth = 2;
    const bw = track * 1.15 * scale;
    const bh = hcg * 1.5 * scale;
    g.beginPath();
    g.moveTo(-bw / 2, -0.1 * scale);
    g.lineTo(-bw / 2, -bh * 0.55);
    g.lineTo(-bw * 0.36, -bh);
    g.lineTo(bw * 0.36, -bh);
    g.lineTo(bw / 2, -bh * 0.55);
    g.lineTo(bw / 2, -0.1 * scale);
    g.closePath(); g.fill(); g.stroke();
    g.fillStyle = "#e7f5ff";
    g.fillRect(-bw * 0.3, -bh * 0.93, bw * 0.6, bh * 0.3); // rear window
    g.restore();
    // lateral acceleration arrow at the CG height (+ = to the car's left = screen left)
    if (AY) {
      const ay = finite(AY.values[i]);
      const len = (ay / ayMax) * w * 0.3;
      const ay0 = groundY - hcg * scale * 1.6;
      g.strokeStyle = "#d9480f"; g.fillStyle = "#d9480f"; g.lineWidth = 3;
      g.beginPath(); g.moveTo(cx, ay0); g.lineTo(cx - len, ay0); g.stroke();
      if (Math.abs(len) > 4) {
        const dir = len > 0 ? -1 : 1;
        g.beginPath(); g.moveTo(cx - len, ay0); g.lineTo(cx - len - dir * 8, ay0 - 5); g.lineTo(cx - len - dir * 8, ay0 + 5);
        g.closePath(); g.fill();
      }
    }
    out.roll.textContent = `${fmt(phi * 180 / Math.PI, 3)}° (drawn ×${rollScale})`;
    out.ay.textContent = AY ? `${fmt(finite(AY.values[i]), 3)} m/s²` : "–";
  }

  function topView(g, x0, w, H, i) {
    const scale = Math.min(w / (track * 3.2), H / (wb * 1.9));
    const cx = x0 + w / 2;
    const cy = H / 2 + 8;
    // path so far, in the car's frame (the car stays heading up)
    if (X && Y && roles.yaw) {
      const psi = finite(roles.yaw.values[i]);
      const x = finite(X.values[i]); const y = finite(Y.values[i]);
      const c = Math.cos(psi); const s = Math.sin(psi);
      g.strokeStyle = "#ffd43b"; g.lineWidth = 2; g.beginPath();
      const stepK = Math.max(1, Math.floor(i / 400));
      let started = false;
      for (let k = 0; k <= i; k += stepK) {
        const dx = finite(X.values[k]) - x; const dy = finite(Y.values[k]) - y;
        const fwd = c * dx + s * dy; const left = -s * dx + c * dy;
        const px = cx - left * scale; const py = cy - fwd * scale;
        if (!started) { g.moveTo(px, py); started = true; } else g.lineTo(px, py);
      }
      g.stroke();
    }
    g.fillStyle = "rgba(31, 95, 168, 0.85)";
    g.strokeStyle = "#0b3d6b"; g.lineWidth = 2;
    const bl = wb * 1.55 * scale;
    const bw = track * 1.1 * scale;
    g.fillRect(cx - bw / 2, cy - bl * 0.58, bw, bl);
    g.strokeRect(cx - bw / 2, cy - bl * 0.58, bw, bl);
    g.fillStyle = "#e7f5ff";
    g.fillRect(cx - bw * 0.38, cy - bl * 0.36, bw * 0.76, bl * 0.16); // windscreen
    const wl = 0.62 * scale; const ww = 0.21 * scale;
    const wheels = [[-1, wb / 2, SFL], [1, wb / 2, SFR], [-1, -wb / 2, null], [1, -wb / 2, null]];
    for (const [side, ax, S] of wheels) {
      const d = S ? finite(S.values[i]) * toRad : 0;
      g.save();
      g.translate(cx + side * (track / 2) * scale, cy - ax * scale);
      g.rotate(-d * steerScale);
      g.fillStyle = "#212529";
      g.fillRect(-ww / 2, -wl / 2, ww, wl);
      g.restore();
    }
    const dl = SFL ? finite(SFL.values[i]) * toRad * 180 / Math.PI : 0;
    const dr = SFR ? finite(SFR.values[i]) * toRad * 180 / Math.PI : 0;
    out.steer.textContent = `FL ${fmt(dl, 3)}°, FR ${fmt(dr, 3)}° (drawn ×${steerScale})`;
    out.speed.textContent = SPEED ? `${fmt(SPEED.values[i], 3)} m/s` : "–";
  }

  function draw(i) {
    index = i;
    const g = surface.ctx;
    const W = surface.width;
    const H = surface.height;
    g.clearRect(0, 0, W, H);
    g.fillStyle = "#dfe9d8";
    g.fillRect(0, 0, W, H);
    const half = W / 2;
    rearView(g, 0, half, H, i);
    g.fillStyle = "#c3cfc0"; g.fillRect(half - 1, 0, 2, H);
    topView(g, half, W - half, H, i);
    const phi = ROLL ? finite(ROLL.values[i]) * toRad * 180 / Math.PI : 0;
    surface.canvas.setAttribute("aria-label", `The car at t = ${fmt(times[i], 3)} s: roll ${fmt(phi, 3)} degrees`);
    host.dataset.roll = String(phi);
  }
  surface.onResize(() => draw(index));
  draw(0);
  return { draw, destroy: () => surface.destroy() };
}
