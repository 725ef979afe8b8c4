"""ECE R13 Annex 10 adhesion-utilisation check and the Annex 4 MFDD (physics only).

Every number comes from ``models/data/ece_r13.json`` (with its source and a ``confirmed`` flag);
nothing regulatory is written in this code. Formulas (braking-regulations.md section 2):

    N_1 = m g (l_2 + z h)/L,   N_2 = m g (l_1 - z h)/L,   f_i = T_i/N_i,   z = (T_1 + T_2)/(m g)
    fixed split beta = T_1/(T_1 + T_2):  f_1 = beta z L/(l_2 + z h),  f_2 = (1 - beta) z L/(l_1 - z h)
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from models.brakes import BrakeSystem

DATA_FILE = Path(__file__).with_name("data") / "ece_r13.json"


@dataclass(frozen=True)
class Rules:
    """The regulation's numbers as plain floats, plus the raw file (with sources and flags)."""

    g: float
    a_k_min: float
    a_z_at_k_min: float
    a_slope: float
    a_z_max: float  # z where the braking-rate line reaches k_max
    b_z_min: float
    b_z_max: float
    band: float
    band_z_min: float
    band_z_max: float
    rear_z0: float
    rear_k0: float
    rear_slope: float
    rear_upper_z: float
    mfdd_min: float
    raw: dict = field(repr=False, compare=False, default_factory=dict)

    def unconfirmed(self) -> list[str]:
        """Dotted names of every number whose ``confirmed`` flag is false."""
        out = []
        for group, body in self.raw.items():
            if not isinstance(body, dict):
                continue
            if "confirmed" in body and not body["confirmed"]:
                out.append(group)
            for name, item in body.items():
                if isinstance(item, dict) and "confirmed" in item and not item["confirmed"]:
                    out.append(f"{group}.{name}")
        return out

    def braking_rate_limit(self, z):
        """Line (A): the largest adhesion either axle may use at braking rate z."""
        return self.a_k_min + (np.asarray(z) - self.a_z_at_k_min) / self.a_slope

    def rear_line(self, z):
        """Line (B') for z >= rear_z0: the largest adhesion the rear axle may use."""
        return self.rear_k0 + (np.asarray(z) - self.rear_z0) / self.rear_slope


@lru_cache(maxsize=4)
def load_rules(path: str | None = None) -> Rules:
    raw = json.loads(Path(path or DATA_FILE).read_text(encoding="utf-8"))
    v = lambda group, name: float(raw[group][name]["value"])  # noqa: E731
    a_k_min, a_z0, a_slope = v("braking_rate", "k_min"), v("braking_rate", "z_at_k_min"), v("braking_rate", "slope")
    a_z_max = a_z0 + a_slope * (v("braking_rate", "k_max") - a_k_min)
    alt = "lock_sequence_alternative"
    return Rules(
        g=float(raw["g"]["value"]),
        a_k_min=a_k_min, a_z_at_k_min=a_z0, a_slope=a_slope, a_z_max=round(a_z_max, 12),
        b_z_min=v("lock_sequence", "z_min"), b_z_max=v("lock_sequence", "z_max"),
        band=v(alt, "band"), band_z_min=v(alt, "z_min"), band_z_max=v(alt, "z_max"),
        rear_z0=v(alt, "rear_z0"), rear_k0=v(alt, "rear_k0"), rear_slope=v(alt, "rear_slope"),
        rear_upper_z=v(alt, "rear_upper_z"),
        mfdd_min=v("type0", "mfdd_min"),
        raw=raw,
    )


# ------------------------------------------------------------------------------------------------
# Adhesion utilisation
# ------------------------------------------------------------------------------------------------


def axle_loads(z, m: float, l1: float, h: float, L: float, g: float):
    """(N_1, N_2) while braking at rate z (N)."""
    z = np.asarray(z, dtype=float)
    l2 = L - l1
    return m * g * (l2 + z * h) / L, m * g * (l1 - z * h) / L


def adhesion_fixed_split(z, beta: float, l1: float, h: float, L: float):
    """Closed forms f_1 = beta z L/(l_2 + z h), f_2 = (1 - beta) z L/(l_1 - z h)."""
    z = np.asarray(z, dtype=float)
    l2 = L - l1
    return beta * z * L / (l2 + z * h), (1.0 - beta) * z * L / (l1 - z * h)


@dataclass
class AdhesionCurves:
    """f_1, f_2 over z for one load state, with the pressures that give each z."""

    z: np.ndarray
    f1: np.ndarray
    f2: np.ndarray
    p_front: np.ndarray
    p_rear: np.ndarray
    z_max: float  # z at full application pressure


def adhesion_curves(brakes: BrakeSystem, m: float, l1: float, h: float, L: float, g: float,
                    z: np.ndarray | None = None, n_grid: int = 1201) -> AdhesionCurves:
    """f_1(z), f_2(z) of a design on a z grid (default 0..z_max); NaN where z > z_max.

    z(p) is piecewise linear in the demand p with kinks in the pressure grid, so inverting it by
    linear interpolation is exact; T_i then follow from p.
    """
    P2 = m * g * l1 / L  # static rear axle load: what the valve senses
    p = brakes.pressure_grid(P2, n_grid)
    T1, T2 = brakes.axle_forces(p, P2)
    zp = (T1 + T2) / (m * g)
    z_max = float(zp[-1])
    if z is None:
        z = np.linspace(0.0, z_max, 301)
    z = np.asarray(z, dtype=float)
    # first pressure where z starts rising (below the threshold z stays 0)
    start = int(np.searchsorted(zp, 0.0, side="right")) - 1
    pz = np.interp(z, zp[start:], p[start:])
    T1z, T2z = brakes.axle_forces(pz, P2)
    N1, N2 = axle_loads(z, m, l1, h, L, g)
    with np.errstate(divide="ignore", invalid="ignore"):
        f1 = np.where(z > 0, T1z / N1, 0.0)
        f2 = np.where(z > 0, T2z / N2, 0.0)
    out = (z > z_max * (1 + 1e-12)) | (N2 <= 0)
    f1 = np.where(out, np.nan, f1)
    f2 = np.where(out, np.nan, f2)
    return AdhesionCurves(z=z, f1=f1, f2=f2, p_front=np.where(out, np.nan, pz),
                          p_rear=np.where(out, np.nan, brakes.rear_pressure(pz, P2)), z_max=z_max)


# ------------------------------------------------------------------------------------------------
# Compliance check
# ------------------------------------------------------------------------------------------------


def _ranges(z: np.ndarray, bad: np.ndarray) -> list[list[float]]:
    """Contiguous [z_start, z_end] ranges where ``bad`` holds."""
    out: list[list[float]] = []
    start = None
    for i, b in enumerate(bad):
        if b and start is None:
            start = i
        if start is not None and (not b or i == len(bad) - 1):
            end = i if b else i - 1
            out.append([round(float(z[start]), 4), round(float(z[end]), 4)])
            start = None
    return out


@dataclass
class ConditionResult:
    name: str
    passed: bool
    margin: float  # >= 0 when passed (adhesion units, or m/s^2 for type0)
    failing_ranges: list[list[float]]
    detail: str
    extra: dict[str, Any] = field(default_factory=dict)


def kink_rates(brakes: BrakeSystem, m: float, l1: float, L: float, g: float) -> np.ndarray:
    """Braking rates where f_1(z) or f_2(z) changes slope (threshold, valve knee, rear cut-in),
    and z_max at full application pressure (the last entry)."""
    P2 = m * g * l1 / L
    p = np.array([*brakes.pressure_kinks(P2), brakes.max_pressure], dtype=float)
    T1, T2 = brakes.axle_forces(p, P2)
    return (T1 + T2) / (m * g)


def _worst(z: np.ndarray, values: np.ndarray, sel: np.ndarray, fun) -> tuple[float, float]:
    """(smallest value, its z) of a condition's slack over the selected samples.

    The samples hold every range end, kink and z_max, so between two neighbouring samples the
    slack is smooth (f_i is a ratio of two linear functions of z there) and its smallest value is
    either a sample or a stationary point next to the smallest sample: that neighbourhood is searched
    with scipy's bounded Brent method, and the smaller of the two is kept.
    """
    idx = np.nonzero(sel)[0]
    if idx.size == 0:
        return float("nan"), float("nan")
    pos = int(np.argmin(values[idx]))
    best, z_best = float(values[idx[pos]]), float(z[idx[pos]])
    lo, hi = float(z[idx[max(pos - 1, 0)]]), float(z[idx[min(pos + 1, idx.size - 1)]])
    if hi > lo:
        opt = minimize_scalar(lambda x: float(fun(np.array([x]))[0]), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12})
        if opt.success and opt.fun < best:
            best, z_best = float(opt.fun), float(opt.x)
    return best, z_best


def _with_point(ranges: list[list[float]], worst: float, z_worst: float) -> list[list[float]]:
    """A violation found only between the samples is still reported, as a one-point range."""
    if worst < -TOL and not any(a <= round(z_worst, 4) <= b for a, b in ranges):
        ranges = sorted([*ranges, [round(z_worst, 4), round(z_worst, 4)]])
    return ranges


TOL = 1e-12  # slack below -TOL fails


def check_compliance(brakes: BrakeSystem, m: float, l1: float, h: float, L: float, mu_peak: float,
                     rules: Rules | None = None, dz: float = 0.001) -> list[ConditionResult]:
    """The three conditions for one load state: braking_rate (A), lock_sequence (B or B'), type0.

    Evaluated on a z grid of step ``dz`` plus, exactly, every range end of the rules, every kink of
    f_1, f_2 and z_max (full pressure), where a violation may sit alone; the smallest slack of each
    condition is then refined between its neighbouring samples (see :func:`_worst`).
    """
    r = rules or load_rules()
    g = r.g
    z_hi = max(r.a_z_max, r.rear_upper_z)
    grid = np.round(np.arange(0.0, z_hi + dz / 2, dz), 10)
    ends = [r.a_z_at_k_min, r.a_z_max, r.b_z_min, r.b_z_max, r.band_z_min, r.band_z_max, r.rear_z0, r.rear_upper_z]
    special = np.concatenate([np.asarray(ends, dtype=float), kink_rates(brakes, m, l1, L, g)])
    z = np.unique(np.concatenate([grid, special[(special >= 0.0) & (special <= z_hi)]]))
    c = adhesion_curves(brakes, m, l1, h, L, g, z)

    def curves(zz):
        cz = adhesion_curves(brakes, m, l1, h, L, g, zz)
        return cz.f1, cz.f2

    reach = np.isfinite(c.f1)  # z reachable with the available pressure
    fmax = np.fmax(c.f1, c.f2)
    results: list[ConditionResult] = []

    def inside(lo: float, hi: float) -> np.ndarray:
        return (z >= lo - TOL) & (z <= hi + TOL) & reach

    # (A) braking rate
    def slack_a(zz):
        f1, f2 = curves(zz)
        return r.braking_rate_limit(zz) - np.fmax(f1, f2)

    sel = inside(r.a_z_at_k_min, r.a_z_max)
    slack = np.where(sel, r.braking_rate_limit(z) - fmax, np.inf)
    margin, z_a = _worst(z, slack, sel, slack_a)
    bad = sel & (slack < -TOL)
    results.append(ConditionResult(
        "braking_rate", not margin < -TOL, margin, _with_point(_ranges(z, bad), margin, z_a),
        f"max(f1, f2) <= {r.a_k_min:g} + (z - {r.a_z_at_k_min:g})/{r.a_slope:g} for z in "
        f"[{r.a_z_at_k_min:g}, {r.a_z_max:g}]", {"z_worst": z_a}))

    # (B) front above rear, or (B') band + rear line
    def diff_b(zz):
        f1, f2 = curves(zz)
        return f1 - f2

    def dev_band(zz):
        f1, f2 = curves(zz)
        return r.band - np.fmax(np.abs(f1 - zz), np.abs(f2 - zz))

    def slack_rear(zz):
        return r.rear_line(zz) - curves(zz)[1]

    selb = inside(r.b_z_min, r.b_z_max)
    diff = np.where(selb, c.f1 - c.f2, np.inf)
    margin_b, z_b = _worst(z, diff, selb, diff_b)
    ranges_b = _with_point(_ranges(z, selb & (diff < -TOL)), margin_b, z_b)
    b_ok = not margin_b < -TOL
    selband = inside(r.band_z_min, r.band_z_max)
    dev = np.where(selband, r.band - np.fmax(np.abs(c.f1 - z), np.abs(c.f2 - z)), np.inf)
    selrear = inside(r.rear_z0, r.rear_upper_z)
    rslack = np.where(selrear, r.rear_line(z) - c.f2, np.inf)
    m_band, z_band = _worst(z, dev, selband, dev_band)
    m_rear, z_rear = _worst(z, rslack, selrear, slack_rear)
    bad_alt = (selband & (dev < -TOL)) | (selrear & (rslack < -TOL))
    ranges_alt = _with_point(_with_point(_ranges(z, bad_alt), m_band, z_band), m_rear, z_rear)
    m_alt = min(np.inf if math.isnan(m_band) else m_band, np.inf if math.isnan(m_rear) else m_rear)
    alt_ok = not m_alt < -TOL
    extra_b = {"front_first_passed": b_ok, "front_first_margin": margin_b,
               "alternative_passed": alt_ok, "alternative_margin": m_alt,
               "alternative_failing_ranges": ranges_alt}
    if b_ok:
        results.append(ConditionResult(
            "lock_sequence", True, margin_b, [],
            f"f1 >= f2 for z in [{r.b_z_min:g}, {r.b_z_max:g}]", {"route": "B", **extra_b}))
    else:
        both = _with_point(_ranges(z, (selb & (diff < -TOL)) | bad_alt), margin_b, z_b)
        results.append(ConditionResult(
            "lock_sequence", alt_ok, m_alt if alt_ok else margin_b, [] if alt_ok else both,
            f"f1 >= f2 for z in [{r.b_z_min:g}, {r.b_z_max:g}] fails at z in {ranges_b}; "
            f"alternative: |f - z| <= {r.band:g} there and f2 <= {r.rear_k0:g} + (z - {r.rear_z0:g})/{r.rear_slope:g} "
            f"for z in [{r.rear_z0:g}, {r.rear_upper_z:g}] " + ("passes" if alt_ok else f"fails at z in {ranges_alt}"),
            {"route": "B'" if alt_ok else "none", **extra_b}))

    # Type-0: deceleration at full pressure, where adhesion allows
    z_full = c.z_max
    z_lock = first_lock_rate(brakes, m, l1, h, L, g, mu_peak)
    z_ach = min(z_full, z_lock)
    z_adh = float(r.a_z_at_k_min + r.a_slope * (mu_peak - r.a_k_min))  # what line (A) guarantees at k
    z_req = min(r.mfdd_min / g, z_adh)
    margin_t = (z_ach - z_req) * g
    results.append(ConditionResult(
        "type0", bool(z_ach >= z_req - TOL), float(margin_t), [] if z_ach >= z_req else [[round(z_ach, 4), round(z_req, 4)]],
        f"deceleration without lock-up at {brakes.max_pressure:g} bar: {z_ach * g:.2f} m/s^2 "
        f"(z = {z_ach:.3f}; full pressure gives z = {z_full:.3f}, first lock at z = {z_lock:.3f}); "
        f"required {z_req * g:.2f} m/s^2 = min({r.mfdd_min:g}, what line (A) guarantees at k = {mu_peak:g})",
        {"z_full_pressure": z_full, "z_first_lock": z_lock, "z_achievable": z_ach, "z_required": z_req}))
    return results


def first_lock_rate(brakes: BrakeSystem, m: float, l1: float, h: float, L: float, g: float,
                    mu: float, n: int = 2001) -> float:
    """The braking rate z at which the first axle reaches adhesion mu (inf if not up to p_max).

    Samples z (with every kink and z_max) for the first one where max(f_1, f_2) > mu, then solves
    max(f_1, f_2) = mu exactly in that interval (scipy ``brentq``; the function is continuous).
    """
    kinks = kink_rates(brakes, m, l1, L, g)
    z_max = float(kinks[-1])
    z = np.unique(np.concatenate([np.linspace(0.0, z_max, n), kinks[(kinks > 0.0) & (kinks <= z_max)]]))
    c = adhesion_curves(brakes, m, l1, h, L, g, z)
    fmax = np.fmax(c.f1, c.f2)
    over = np.nonzero(fmax > mu)[0]
    if over.size == 0:
        return float("inf")
    i = int(over[0])
    if i == 0:
        return 0.0

    def excess(zz: float) -> float:
        cz = adhesion_curves(brakes, m, l1, h, L, g, np.array([zz]))
        return float(np.fmax(cz.f1, cz.f2)[0]) - mu

    return float(brentq(excess, float(z[i - 1]), float(z[i]), xtol=1e-14, rtol=4 * np.finfo(float).eps))


def mfdd(speed_kmh: np.ndarray, distance: np.ndarray, v0_kmh: float, rules: Rules | None = None) -> float | None:
    """Mean fully developed deceleration (Annex 4) from a speed trace (km/h) over distance (m)."""
    r = rules or load_rules()
    raw = r.raw["mfdd"]
    vb, ve = raw["vb_fraction"]["value"] * v0_kmh, raw["ve_fraction"]["value"] * v0_kmh
    div = raw["divisor"]["value"]
    v = np.asarray(speed_kmh, dtype=float)
    s = np.asarray(distance, dtype=float)
    ib = np.nonzero(v <= vb)[0]
    ie = np.nonzero(v <= ve)[0]
    if ib.size == 0 or ie.size == 0:
        return None

    def dist_at(i: int, target: float) -> float:
        if i == 0:
            return float(s[0])
        v_hi, v_lo = v[i - 1], v[i]
        t = (v_hi - target) / (v_hi - v_lo) if v_hi != v_lo else 1.0
        return float(s[i - 1] + t * (s[i] - s[i - 1]))

    sb, se = dist_at(int(ib[0]), vb), dist_at(int(ie[0]), ve)
    if se <= sb:
        return None
    return float((vb**2 - ve**2) / (div * (se - sb)))
