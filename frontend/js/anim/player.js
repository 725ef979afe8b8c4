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

export function createPlayer(times, onFrame, { speed = 0.25 } = {}) {
  const t0 = times.length ? times[0] : 0;
  const t1 = times.length ? times[times.length - 1] : 0;
  const span = Math.max(t1 - t0, 1e-9);
  const STEPS = 1000;
  let t = t0;
  let playing = false;
  let raf = 0;
  let last = 0;
  let rate = speed;

  const sliderId = uniqueId("scrub");
  const playBtn = h("button.btn.play", { type: "button", "aria-pressed": "false", dataset: { testid: "anim-play" } }, "▶ Play");
  const slider = h("input", { type: "range", id: sliderId, min: 0, max: STEPS, step: 1, value: 0, "aria-valuetext": "", dataset: { testid: "anim-scrub" } });
  const readout = h("output.time-readout", { for: sliderId, "aria-live": "off" }, "");
  const rateId = uniqueId("rate");
  const rateSel = h("select", { id: rateId },
    [0.05, 0.1, 0.25, 0.5, 1, 2].map((r) => h("option", { value: r, selected: r === rate }, `${r}×`)));
  const el = h("div.player",
    playBtn,
    h("label.visually-hidden", { for: sliderId }, "Time"),
    slider,
    readout,
    h("label.rate", { for: rateId }, "speed "), rateSel);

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
