"""ECE R13 Annex 10 adhesion-utilisation check and the Annex 4 MFDD (physics only).

Every number comes from ``models/data/ece_r13.json`` (with its source and a ``confirmed`` flag);
nothing regulatory is written in this code. Formulas (braking-regulations.md section 2):

    N_1 = m g (l_2 + z h)/L,   N_2 = m g (l_1 - z h)/L,   f_i = T_i/N_i,   z = (T_1 + T_2)/(m g)
    fixed split beta = T_1/(T_1 + T_2):  f_1 = beta z L/(l_2 + z h),  f_2 = (1 - beta) z L/(l_1 - z h)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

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


def check_compliance(brakes: BrakeSystem, m: float, l1: float, h: float, L: float, mu_peak: float,
                     rules: Rules | None = None, dz: float = 0.001) -> list[ConditionResult]:
    """The three conditions for one load state: braking_rate (A), lock_sequence (B or B'), type0."""
    r = rules or load_rules()
    g = r.g
    z_hi = max(r.a_z_max, r.rear_upper_z)
    z = np.round(np.arange(0.0, z_hi + dz / 2, dz), 10)
    c = adhesion_curves(brakes, m, l1, h, L, g, z)
    reach = np.isfinite(c.f1)  # z reachable with the available pressure
    fmax = np.fmax(c.f1, c.f2)
    results: list[ConditionResult] = []

    # (A) braking rate
    sel = (z >= r.a_z_at_k_min - 1e-12) & (z <= r.a_z_max + 1e-12) & reach
    lim = r.braking_rate_limit(z)
    slack = np.where(sel, lim - fmax, np.inf)
    bad = sel & (slack < -1e-12)
    margin = float(np.min(slack[sel])) if sel.any() else float("nan")
    results.append(ConditionResult(
        "braking_rate", not bad.any(), margin, _ranges(z, bad),
        f"max(f1, f2) <= {r.a_k_min:g} + (z - {r.a_z_at_k_min:g})/{r.a_slope:g} for z in "
        f"[{r.a_z_at_k_min:g}, {r.a_z_max:g}]"))

    # (B) front above rear, or (B') band + rear line
    selb = (z >= r.b_z_min - 1e-12) & (z <= r.b_z_max + 1e-12) & reach
    diff = np.where(selb, c.f1 - c.f2, np.inf)
    bad_b = selb & (diff < -1e-12)
    margin_b = float(np.min(diff[selb])) if selb.any() else float("nan")
    selband = (z >= r.band_z_min - 1e-12) & (z <= r.band_z_max + 1e-12) & reach
    dev = np.where(selband, r.band - np.fmax(np.abs(c.f1 - z), np.abs(c.f2 - z)), np.inf)
    selrear = (z >= r.rear_z0 - 1e-12) & (z <= r.rear_upper_z + 1e-12) & reach
    rslack = np.where(selrear, r.rear_line(z) - c.f2, np.inf)
    bad_alt = (selband & (dev < -1e-12)) | (selrear & (rslack < -1e-12))
    m_alt = min(float(np.min(dev[selband])) if selband.any() else np.inf,
                float(np.min(rslack[selrear])) if selrear.any() else np.inf)
    alt_ok = not bad_alt.any()
    extra_b = {"front_first_passed": not bad_b.any(), "front_first_margin": margin_b,
               "alternative_passed": alt_ok, "alternative_margin": m_alt,
               "alternative_failing_ranges": _ranges(z, bad_alt)}
    if not bad_b.any():
        results.append(ConditionResult(
            "lock_sequence", True, margin_b, [],
            f"f1 >= f2 for z in [{r.b_z_min:g}, {r.b_z_max:g}]", {"route": "B", **extra_b}))
    else:
        results.append(ConditionResult(
            "lock_sequence", alt_ok, m_alt if alt_ok else margin_b, [] if alt_ok else _ranges(z, bad_b | bad_alt),
            f"f1 >= f2 for z in [{r.b_z_min:g}, {r.b_z_max:g}] fails at z in {_ranges(z, bad_b)}; "
            f"alternative: |f - z| <= {r.band:g} there and f2 <= {r.rear_k0:g} + (z - {r.rear_z0:g})/{r.rear_slope:g} "
            f"for z in [{r.rear_z0:g}, {r.rear_upper_z:g}] " + ("passes" if alt_ok else f"fails at z in {_ranges(z, bad_alt)}"),
            {"route": "B'" if alt_ok else "none", **extra_b}))

    # Type-0: deceleration at full pressure, where adhesion allows
    z_full = c.z_max
    z_lock = first_lock_rate(brakes, m, l1, h, L, g, mu_peak)
    z_ach = min(z_full, z_lock)
    z_adh = float(r.a_z_at_k_min + r.a_slope * (mu_peak - r.a_k_min))  # what line (A) guarantees at k
    z_req = min(r.mfdd_min / g, z_adh)
    margin_t = (z_ach - z_req) * g
    results.append(ConditionResult(
        "type0", bool(z_ach >= z_req - 1e-12), float(margin_t), [] if z_ach >= z_req else [[round(z_ach, 4), round(z_req, 4)]],
        f"deceleration without lock-up at {brakes.max_pressure:g} bar: {z_ach * g:.2f} m/s^2 "
        f"(z = {z_ach:.3f}; full pressure gives z = {z_full:.3f}, first lock at z = {z_lock:.3f}); "
        f"required {z_req * g:.2f} m/s^2 = min({r.mfdd_min:g}, what line (A) guarantees at k = {mu_peak:g})",
        {"z_full_pressure": z_full, "z_first_lock": z_lock, "z_achievable": z_ach, "z_required": z_req}))
    return results


def first_lock_rate(brakes: BrakeSystem, m: float, l1: float, h: float, L: float, g: float,
                    mu: float, n: int = 2001) -> float:
    """The braking rate z at which the first axle reaches adhesion mu (inf if not up to p_max)."""
    c = adhesion_curves(brakes, m, l1, h, L, g, np.linspace(0.0, adhesion_curves(brakes, m, l1, h, L, g,
                        np.zeros(1)).z_max, n))
    fmax = np.fmax(c.f1, c.f2)
    over = np.nonzero(fmax > mu)[0]
    if over.size == 0:
        return float("inf")
    i = int(over[0])
    if i == 0:
        return 0.0
    # linear interpolation of the crossing
    t = (mu - fmax[i - 1]) / (fmax[i] - fmax[i - 1])
    return float(c.z[i - 1] + t * (c.z[i] - c.z[i - 1]))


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
