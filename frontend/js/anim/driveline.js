// "driveline": engine and vehicle inertias as rotating discs, the clutch (slipping / locked) with
// its torque as a bar, the drive shaft drawn with (exaggerated) twist, and the backlash gap.
//
// Roles (any subset; labs map them to their series):
//   angle_engine | angle_1, angle_vehicle | angle_2 (rad) turn the discs (integrated from the speeds
//   when absent); omega_engine | omega_1, omega_vehicle | omega_2 (rad/s) are the speeds shown
//   clutch_torque (N*m), shaft_torque (N*m), shaft_twist (rad), backlash_gap | gap (rad, position in the gap)
// Options: clutch_capacity (N*m), backlash (rad, total gap), shaft_stiffness (N*m/rad).
import { autoCanvas, integrate, maxAbs, pick } from "./index.js";
import { fmt } from "../format.js";

const C = { ink: "#1d2530", muted: "#6b7480", engine: "#1f5fa8", vehicle: "#2b8a3e", clutch: "#d9480f", shaft: "#868e96", bg: "#f6f8fa", ok: "#2b8a3e" };

export function driveline(host, ctx) {
  const { times, roles, options } = ctx;
  const surface = autoCanvas(host, "Driveline animation: engine disc, clutch, drive shaft and vehicle disc");
  const n = times.length;
  const a1 = pick(roles, "angle_engine", "angle_1", "phi_1");
  const a2 = pick(roles, "angle_vehicle", "angle_2", "phi_2");
  // Speeds are shown only as the lab's own speed signals: a speed differentiated from sampled
  // angles is off at every kink (lock-up, the start) and would contradict the plots.
  const w1 = pick(roles, "omega_engine", "omega_1", "engine_speed");
  const w2 = pick(roles, "omega_vehicle", "omega_2", "vehicle_speed_clutch_side");
  const ang1 = a1 ? a1.values : w1 ? integrate(times, w1.values) : new Float64Array(n);
  const ang2 = a2 ? a2.values : w2 ? integrate(times, w2.values) : new Float64Array(n);
  const mc = pick(roles, "clutch_torque");
  const ms = pick(roles, "shaft_torque");
  const tw = pick(roles, "shaft_twist", "twist");
  const gap = pick(roles, "backlash_gap", "gap", "backlash_position");
  const capacity = Number(options.clutch_capacity) || (mc ? maxAbs(mc.values) : 1) || 1;
  const msMax = (ms ? maxAbs(ms.values) : 0) || 1;
  let twist = tw ? tw.values : null;
  if (!twist && ms && Number(options.shaft_stiffness) > 0) twist = ms.values.map((v) => v / Number(options.shaft_stiffness));
  const twistMax = twist ? maxAbs(twist) : 0;
  const backlash = Number(options.backlash) || (gap ? 2 * maxAbs(gap.values) : 0);
  let index = 0;

  function disc(g, cx, cy, r, angle, color, label, speed) {
    g.save();
    g.translate(cx, cy);
    g.fillStyle = "#fff";
    g.strokeStyle = color;
    g.lineWidth = 3;
    g.beginPath(); g.arc(0, 0, r, 0, 2 * Math.PI); g.fill(); g.stroke();
    g.rotate(-angle); // positive angle counter-clockwise on screen
    g.lineWidth = 2;
    for (let k = 0; k < 6; k++) {
      g.rotate(Math.PI / 3);
      g.beginPath(); g.moveTo(r * 0.18, 0); g.lineTo(r * 0.92, 0); g.stroke();
    }
    g.fillStyle = color;
    g.beginPath(); g.arc(r * 0.72, 0, r * 0.1, 0, 2 * Math.PI); g.fill(); // marker
    g.restore();
    g.fillStyle = C.ink;
    g.font = "600 13px system-ui, sans-serif";
    g.textAlign = "center";
    g.fillText(label, cx, cy + r + 20);
    if (speed !== null) {
      g.font = "12px system-ui, sans-serif";
      g.fillStyle = C.muted;
      g.fillText(`ω = ${fmt(speed, 4)} rad/s`, cx, cy + r + 36);
    }
  }

  function draw(i) {
    index = i;
    const g = surface.ctx;
    // On a narrow screen the whole drawing is scaled down from a 640 px wide layout, so the
    // labels keep their places instead of running into each other.
    const k = surface.width < 640 ? surface.width / 640 : 1;
    const W = surface.width / k;
    const H = surface.height / k;
    g.save();
    g.scale(k, k);
    g.clearRect(0, 0, W, H);
    g.fillStyle = C.bg;
    g.fillRect(0, 0, W, H);
    const cy = H * 0.42;
    const r1 = Math.min(H * 0.26, W * 0.09);
    const r2 = Math.min(H * 0.32, W * 0.12);
    const xE = W * 0.12;
    const xC = W * 0.31;
    const xS0 = W * 0.36;
    const xS1 = W * 0.72;
    const xV = W * 0.86;
    const om1 = w1 ? w1.values[i] : null;
    const om2 = w2 ? w2.values[i] : null;
    // engine -> clutch input shaft
    g.fillStyle = C.shaft;
    g.fillRect(xE, cy - 5, xC - xE - 8, 10);
    disc(g, xE, cy, r1, ang1[i] || 0, C.engine, "engine J₁", om1);
    // clutch plates
    const torque = mc ? mc.values[i] : 0;
    const slipping = om1 !== null && om2 !== null ? Math.abs(om1 - om2) > 5e-3 * Math.max(1, Math.abs(om1)) : Math.abs(torque) > 0;
    const engaged = Math.abs(torque) > 1e-9;
    const plateH = r1 * 2.2;
    const gapPx = engaged ? 2 : 8;
    g.fillStyle = C.engine;
    g.fillRect(xC - 8 - gapPx / 2, cy - plateH / 2, 8, plateH);
    g.fillStyle = C.vehicle;
    g.fillRect(xC + gapPx / 2, cy - plateH / 2, 8, plateH);
    g.font = "600 12px system-ui, sans-serif";
    g.textAlign = "center";
    g.fillStyle = !engaged ? C.muted : slipping ? C.clutch : C.ok;
    g.fillText(!engaged ? "clutch open" : slipping ? "clutch slipping" : "clutch locked", xC, cy - plateH / 2 - 10);
    // clutch torque bar
    const barW = Math.max(60, (xS1 - xS0) * 0.45);
    const barX = xC - barW / 2 + 20;
    const barY = H - 34;
    g.fillStyle = "#e9ecef";
    g.fillRect(barX, barY, barW, 12);
    g.fillStyle = C.clutch;
    g.fillRect(barX, barY, barW * Math.min(1, Math.abs(torque) / capacity), 12);
    g.strokeStyle = C.muted; g.lineWidth = 1; g.strokeRect(barX, barY, barW, 12);
    g.fillStyle = C.ink;
    g.font = "12px system-ui, sans-serif";
    g.textAlign = "left";
    g.fillText(`clutch torque ${fmt(torque, 4)} N·m`, barX, barY - 5);
    // shaft with twist: helix lines whose phase varies along the shaft by the (exaggerated) twist
    const R = Math.max(8, r1 * 0.28);
    g.fillStyle = "#dee2e6";
    g.fillRect(xS0, cy - R, xS1 - xS0, 2 * R);
    g.strokeStyle = C.shaft; g.lineWidth = 1; g.strokeRect(xS0, cy - R, xS1 - xS0, 2 * R);
    g.fillStyle = C.shaft;
    g.fillRect(xC + 8, cy - 5, xS0 - xC - 8, 10);
    const twistNow = twist ? twist[i] || 0 : 0;
    const gain = twistMax > 0 ? (0.6 * Math.PI) / twistMax : 0;
    const base = ang2[i] || 0;
    g.strokeStyle = ms ? (Math.abs(ms.values[i]) > 0.02 * msMax ? C.clutch : C.ink) : C.ink;
    g.lineWidth = 1.6;
    const M = 4;
    for (let m = 0; m < M; m++) {
      g.beginPath();
      let pen = false;
      for (let k = 0; k <= 60; k++) {
        const s = k / 60;
        const phi = base + (1 - s) * twistNow * gain + (2 * Math.PI * m) / M;
        const front = Math.cos(phi) > 0;
        const x = xS0 + s * (xS1 - xS0);
        const y = cy - R * Math.sin(phi) * 0.92;
        if (front && !pen) { g.moveTo(x, y); pen = true; } else if (front) g.lineTo(x, y); else pen = false;
      }
      g.stroke();
    }
    g.fillStyle = C.ink;
    g.textAlign = "center";
    g.font = "12px system-ui, sans-serif";
    const shaftText = ms ? `shaft torque ${fmt(ms.values[i], 4)} N·m` : "drive shaft";
    g.fillText(twist ? `${shaftText}, twist ${fmt(twistNow, 3)} rad` : shaftText, (xS0 + xS1) / 2, cy + R + 18);
    // backlash gap indicator
    if (backlash > 0 || gap) {
      const gx0 = xS0 + (xS1 - xS0) * 0.25;
      const gw = (xS1 - xS0) * 0.5;
      const gy = cy - R - 34;
      g.strokeStyle = C.muted; g.lineWidth = 1;
      g.strokeRect(gx0, gy, gw, 12);
      g.fillStyle = C.ink;
      g.font = "12px system-ui, sans-serif";
      g.fillText(`backlash ${fmt(backlash, 3)} rad`, gx0 + gw / 2, gy - 5);
      if (gap) {
        const pos = gap.values[i] || 0;
        const frac = backlash > 0 ? Math.max(-0.5, Math.min(0.5, pos / backlash)) : 0;
        const inContact = backlash > 0 && Math.abs(Math.abs(pos) - backlash / 2) < 0.02 * backlash;
        g.fillStyle = inContact ? C.clutch : C.engine;
        g.fillRect(gx0 + gw / 2 + frac * gw - 4, gy + 1, 8, 10);
      }
    }
    g.fillStyle = C.shaft;
    g.fillRect(xS1, cy - 5, xV - xS1, 10);
    disc(g, xV, cy, r2, base, C.vehicle, "vehicle J₂", om2);
    g.restore();
  }
  surface.onResize(() => draw(index));
  draw(0);
  return { draw, destroy: () => surface.destroy() };
}
