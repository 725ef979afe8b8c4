// Numbers with sensible significant figures, units, dates.

export const NOISE_FLOOR = 1e-12;

/** A number with `sig` significant figures, no trailing zeros, exponent only when very large/small. */
export function fmt(value, sig = 4) {
  if (value === null || value === undefined) return "—";
  if (typeof value === "boolean") return value ? "yes" : "no";
  if (typeof value !== "number") return String(value);
  if (!Number.isFinite(value)) return String(value);
  const abs = Math.abs(value);
  // below any signal's resolution (a float's rounding of a quantity that is zero: "1.3e-17 deg" of roll
  // driving straight, "1.6e-100 kJ" of kinetic energy at rest): it is 0, and shown so
  if (value === 0 || abs < NOISE_FLOOR) return "0";
  if (abs >= 1e6 || abs < 1e-3) {
    const [m, e] = value.toExponential(sig - 1).split("e");
    return `${trimZeros(m)}e${Number(e)}`;
  }
  const digits = Math.max(0, sig - 1 - Math.floor(Math.log10(abs)));
  return trimZeros(value.toFixed(Math.min(digits, 12)));
}

function trimZeros(s) {
  return s.includes(".") ? s.replace(/\.?0+$/, "") : s;
}

/** Pretty unit: "N*m" -> "N·m", "kg*m^2" and "kg m^2" -> "kg·m²", "-" -> "". */
export function unitText(unit) {
  if (!unit || unit === "-" || unit === "1") return "";
  const sup = { "2": "²", "3": "³", "-1": "⁻¹", "-2": "⁻²", "-3": "⁻³" };
  return unit.trim().replace(/\s*\*\s*|\s+/g, "·").replace(/\^(-?\d)/g, (m, d) => sup[d] ?? m);
}

/** "12.5 N·m", or "12.5" when dimensionless (written as "12.5 (–)" is noisy). */
export function withUnit(value, unit, sig = 4) {
  const u = unitText(unit);
  return u ? `${fmt(value, sig)}\u00a0${u}` : fmt(value, sig); // no-break space: never a unit alone on a line
}

/** The unit shown next to an input: "–" for dimensionless so every number has a unit slot. */
export function unitLabel(unit) {
  return unitText(unit) || "–";
}

/** "due 30 May 2031, 17:00" or "no due date". */
export function dueText(iso) {
  return iso ? `due ${fmtDate(iso)}` : "no due date";
}

export function fmtDate(iso) {
  if (!iso) return "no due date";
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return iso;
  return d.toLocaleString(undefined, { year: "numeric", month: "short", day: "numeric", hour: "2-digit", minute: "2-digit" });
}

export function fmtScore(score) {
  if (score === null || score === undefined) return "—";
  return `${Math.round(score * 1000) / 10}\u00a0%`; // no-break space: "57.1 %" never wraps
}

/** Title-case an identifier: "vehicle_mass" -> "Vehicle mass". */
export function humanize(name) {
  const s = String(name).replace(/[_-]+/g, " ").trim();
  return s.charAt(0).toUpperCase() + s.slice(1);
}
