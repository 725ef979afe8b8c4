// Play / pause / scrub over a time vector; calls onFrame(index, t) for every shown frame.
import { h, uniqueId } from "../dom.js";
import { fmt } from "../format.js";

export function indexAt(times, t) {
  let lo = 0;
  let hi = times.length - 1;
  if (hi < 0) return 0;
  if (t <= times[0]) return 0;
  if (t >= times[hi]) return hi;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (times[mid] <= t) lo = mid; else hi = mid;
  }
  return lo;
}

/** Playback rates: slow motion for a clutch's 0.1 s, real time, and 10x / 60x for an 18-minute cycle. */
export const RATES = [0.1, 0.25, 1, 10, 60];

/**
 * The rate a run starts at: the lab's choice, else slow motion for a run of a few seconds (a clutch
 * closing), 10x for one longer than 5 minutes (a cycle plays in under 2 minutes), else real time.
 */
export function defaultRate(times, speed) {
  if (Number.isFinite(speed) && speed > 0) return speed;
  const span = times.length ? times[times.length - 1] - times[0] : 0;
  return span > 300 ? 10 : span < 10 ? 0.25 : 1;
}

/**
 * createPlayer(times, onFrame, {speed, events}): events = [{label, t}] become "Jump to" buttons
 * (the split-friction patch, a gear shift, the lock-up); onFrame(index, t) for every shown frame.
 */
export function createPlayer(times, onFrame, { speed, events = [] } = {}) {
  const t0 = times.length ? times[0] : 0;
  const t1 = times.length ? times[times.length - 1] : 0;
  const span = Math.max(t1 - t0, 1e-9);
  const STEPS = 1000;
  let t = t0;
  let playing = false;
  let raf = 0;
  let last = 0;
  let rate = defaultRate(times, speed);

  const sliderId = uniqueId("scrub");
  const playBtn = h("button.btn.play", { type: "button", "aria-pressed": "false", dataset: { testid: "anim-play" } }, "▶ Play");
  const slider = h("input", { type: "range", id: sliderId, min: 0, max: STEPS, step: 1, value: 0, "aria-valuetext": "", dataset: { testid: "anim-scrub" } });
  const readout = h("output.time-readout", { for: sliderId, "aria-live": "off" }, "");
  const rateId = uniqueId("rate");
  const rates = RATES.includes(rate) ? RATES : [...RATES, rate].sort((a, b) => a - b);
  const rateSel = h("select", { id: rateId, dataset: { testid: "anim-rate" } },
    rates.map((r) => h("option", { value: r, selected: r === rate }, r === 1 ? "1× (real time)" : `${r}×`)));
  const inRun = events.filter((e) => Number.isFinite(e.t) && e.t >= t0 && e.t <= t1).slice(0, 8);
  const jumps = inRun.length ? h("div.jumps", { role: "group", "aria-label": "Jump to an event" }, h("span.muted", "Jump to: "),
    inRun.map((e) => {
      const b = h("button.btn.small", { type: "button", dataset: { testid: "anim-jump" } }, `${e.label} (${fmt(e.t, 3)} s)`);
      // a second before the event: it is seen happening
      b.addEventListener("click", () => { pause(); show(Math.max(t0, e.t - Math.min(1, span * 0.02))); });
      return b;
    })) : null;
  const el = h("div.player",
    playBtn,
    h("label.visually-hidden", { for: sliderId }, "Time"),
    slider,
    readout,
    h("label.rate", { for: rateId }, "speed "), rateSel, jumps);

  function show(newT, fromSlider = false) {
    t = Math.min(Math.max(newT, t0), t1);
    const i = indexAt(times, t);
    if (!fromSlider) slider.value = String(Math.round(((t - t0) / span) * STEPS));
    const text = `t = ${fmt(t, 4)} s`;
    readout.textContent = text;
    slider.setAttribute("aria-valuetext", text);
    el.dataset.time = String(t);
    el.dataset.index = String(i);
    onFrame(i, t);
  }
  function tick(now) {
    if (!playing) return;
    const dt = last ? (now - last) / 1000 : 0;
    last = now;
    let next = t + dt * rate;
    if (next >= t1) { next = t1; show(next); pause(); return; }
    show(next);
    raf = requestAnimationFrame(tick);
  }
  function play() {
    if (playing) return;
    if (t >= t1) t = t0;
    playing = true;
    last = 0;
    playBtn.textContent = "❚❚ Pause";
    playBtn.setAttribute("aria-pressed", "true");
    raf = requestAnimationFrame(tick);
  }
  function pause() {
    playing = false;
    cancelAnimationFrame(raf);
    playBtn.textContent = "▶ Play";
    playBtn.setAttribute("aria-pressed", "false");
  }
  playBtn.addEventListener("click", () => (playing ? pause() : play()));
  slider.addEventListener("input", () => { pause(); show(t0 + (Number(slider.value) / STEPS) * span, true); });
  rateSel.addEventListener("change", () => { rate = Number(rateSel.value); });
  el.addEventListener("keydown", (ev) => {
    if (ev.key === " " && ev.target !== playBtn && ev.target.tagName !== "SELECT") { ev.preventDefault(); playing ? pause() : play(); }
  });
  show(t0);
  return { el, play, pause, show, destroy: pause, get time() { return t; }, get playing() { return playing; } };
}
