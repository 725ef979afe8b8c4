"""Driving cycles and routes: speed over time (data files with provenance headers) and a planar route
of straights, clothoid transitions and arcs whose corners sit where the cycle is slow, with a
split-friction patch in one corner. Physics-free data handling (numpy only).

Files here: ``udds.csv`` (EPA UDDS, 1 Hz, m/s) and ``ece15.csv`` (UNECE R83 elementary urban cycle as
mode-table breakpoints, km/h). Each starts with ``#`` lines naming the regulation and transcription.

Built-in cycles (:func:`builtin_cycle`):
- ``urban-1080``: UDDS t = 0..1052 s (it ends in the stop that starts at 1023 s) plus idling to
  1080 s. UDDS is the urban schedule of the US type approval, 1 Hz measured-style transients with
  17 stops; 1080 s of it is the 18 minutes the exercise asks for without looping a shorter cycle.
- ``ece15x4``: the NEDC urban part, 4 x ECE-15 = 780 s, the European regulatory urban cycle (modal:
  constant accelerations and steady speeds, max 50 km/h), R83's table as breakpoints.

Every cycle is linear between its breakpoints (:class:`Reference`), as the regulations define them.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

DATA_DIR = Path(__file__).parent
KMH = 1 / 3.6


def read_table(path: Path) -> tuple[list[str], np.ndarray]:
    """A CSV with leading ``#`` provenance lines and one header line: (column names, float array)."""
    names: list[str] | None = None
    rows: list[list[float]] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        if names is None:
            names = [c.strip() for c in line.split(",")]
            continue
        rows.append([float(c) for c in line.split(",")])
    return names or [], np.asarray(rows, dtype=float)


def provenance(path: Path) -> str:
    """The ``#`` header of a data file, joined (shown to students with the cycle)."""
    lines = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        lines.append(line[1:].strip())
    return " ".join(lines)


@dataclass(frozen=True)
class Cycle:
    """A speed trace: breakpoints (time [s], speed [m/s]), piecewise linear between them."""

    name: str
    time: np.ndarray
    speed: np.ndarray
    source: str = ""

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0])


def validate_cycle(time, speed, *, max_points: int = 20000, max_speed: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    """Check a custom cycle; ValueError with a sentence naming what is wrong."""
    t = np.asarray(time, dtype=float)
    v = np.asarray(speed, dtype=float)
    if t.ndim != 1 or v.ndim != 1 or t.size != v.size:
        raise ValueError(f"time and speed must be lists of the same length (got {t.size} and {v.size})")
    if t.size < 2 or t.size > max_points:
        raise ValueError(f"a cycle needs 2 to {max_points} points (got {t.size})")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise ValueError("time and speed must be finite numbers")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise ValueError(f"time must increase strictly (time[{k + 1}] = {t[k + 1]:g} <= time[{k}] = {t[k]:g})")
    if np.any(v < 0):
        k = int(np.argmax(v < 0))
        raise ValueError(f"speeds must be >= 0 (speed[{k}] = {v[k]:g})")
    if np.any(v > max_speed):
        k = int(np.argmax(v > max_speed))
        raise ValueError(f"speeds must be <= {max_speed:g} m/s (speed[{k}] = {v[k]:g})")
    return t - t[0], v


@functools.lru_cache(maxsize=None)
def builtin_cycle(name: str) -> Cycle:
    """A built-in cycle, read from its data file once per process (every AWD submission asks for its
    cycle, for the limits and the output size, and each read parsed the CSV: ~2 ms). Its arrays are
    read-only, since every caller shares them."""
    cycle = _parse_builtin_cycle(name)
    cycle.time.setflags(write=False)
    cycle.speed.setflags(write=False)
    return cycle


def _parse_builtin_cycle(name: str) -> Cycle:
    if name == "urban-1080":
        path = DATA_DIR / "udds.csv"
        _, d = read_table(path)
        keep = d[:, 0] <= 1052.0
        t = np.concatenate([d[keep, 0], [1080.0]])
        v = np.concatenate([d[keep, 1], [0.0]])
        return Cycle(name, t, v, "UDDS t = 0..1052 s + idle to 1080 s. " + provenance(path))
    if name == "ece15x4":
        path = DATA_DIR / "ece15.csv"
        _, d = read_table(path)
        t = np.concatenate([d[:, 0] + 195.0 * k for k in range(4)])
        v = np.concatenate([d[:, 1] * KMH for _ in range(4)])
        keep = np.concatenate([[True], np.diff(t) > 0])  # the 195 s breakpoints meet the next 0 s
        return Cycle(name, t[keep], v[keep], "4 x ECE-15. " + provenance(path))
    raise ValueError(f"unknown cycle {name!r}; valid: urban-1080, ece15x4")


BUILTIN_CYCLES = ("urban-1080", "ece15x4")


# --------------------------------------------------------------------------------------------
# Reference trajectory: speed, acceleration and distance on a fine uniform grid
# --------------------------------------------------------------------------------------------


@dataclass
class Reference:
    """The cycle on a uniform grid (``dt``), exactly as the cycle defines it: v(t) linear between the
    breakpoints (a regulation's constant accelerations; no spline, which would turn each ramp into an
    S-curve with a higher peak acceleration), a(t) its slope (piecewise constant), s(t) = integral
    of v. What the driver needs smoothed (its feed-forward acceleration) the driver smooths itself
    (:meth:`models.drivers.SpeedController.aim`); this trace is what a student
    plots as the reference."""

    t: np.ndarray
    v: np.ndarray
    a: np.ndarray
    s: np.ndarray
    dt: float

    @classmethod
    def from_cycle(cls, cycle: Cycle, dt: float = 0.01) -> "Reference":
        t = np.arange(0.0, cycle.duration + dt / 2, dt)
        v = np.interp(t, cycle.time, cycle.speed)
        slope = np.diff(cycle.speed) / np.diff(cycle.time)
        k = np.clip(np.searchsorted(cycle.time, t, side="right") - 1, 0, slope.size - 1)
        a = slope[k]
        # trapezoids on the grid: exact where the breakpoints are grid times (the built-in cycles)
        s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
        return cls(t, v, a, s, dt)

    def stop_indices(self, standstill: float = 1e-3) -> np.ndarray:
        """The samples where the cycle comes to rest after moving (a standstill of any length: the
        UDDS touches 0 km/h for a single second once)."""
        still = self.v <= standstill
        return np.flatnonzero(still[1:] & ~still[:-1]) + 1

    def stops(self, standstill: float = 1e-3) -> int:
        """How many times the cycle comes to rest after moving (:meth:`stop_indices`)."""
        return int(self.stop_indices(standstill).size)

    def at(self, t: float) -> tuple[float, float, float]:
        """(v, a, s) at time t (linear between grid points; held beyond the ends)."""
        x = t / self.dt
        i = int(x)
        n = self.t.size - 1
        if i >= n:
            return float(self.v[-1]), 0.0, float(self.s[-1])
        if i < 0:
            return float(self.v[0]), 0.0, 0.0
        f = x - i
        return (self.v[i] + f * (self.v[i + 1] - self.v[i]), self.a[i] + f * (self.a[i + 1] - self.a[i]),
                self.s[i] + f * (self.s[i + 1] - self.s[i]))

    def time_at_distance(self, s: float) -> float:
        return float(np.interp(s, self.s, self.t))


# --------------------------------------------------------------------------------------------
# Route: curvature over arc length, integrated to x, y, heading
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Corner:
    s_start: float  # where the entry transition starts [m]
    transition: float  # clothoid length on each side [m]
    arc: float  # constant-radius length [m]
    radius: float  # [m]
    direction: int  # +1 left, -1 right

    @property
    def s_end(self) -> float:
        return self.s_start + 2 * self.transition + self.arc


@dataclass(frozen=True)
class Patch:
    """Split friction: on s_start..s_end the left wheels see mu_left, the right wheels mu_right."""

    s_start: float
    s_end: float
    mu_left: float
    mu_right: float


@dataclass
class Route:
    """x, y, heading and curvature on a uniform arc-length grid ``ds`` (first point at the origin,
    heading 0). Beyond the last point the route continues straight."""

    corners: list[Corner]
    ds: float
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    patch: Patch | None = None
    table: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.table = np.vstack([self.x, self.y, self.heading, self.curvature])

    @classmethod
    def build(cls, corners: list[Corner], length: float, ds: float = 0.25, patch: Patch | None = None) -> "Route":
        n = int(math.ceil(length / ds)) + 2
        s = np.arange(n) * ds
        kappa = np.zeros(n)
        for c in corners:
            k0 = c.direction / c.radius
            a, b, e = c.s_start, c.s_start + c.transition, c.s_start + c.transition + c.arc
            z = c.s_end
            kappa += k0 * np.interp(s, [a, b, e, z], [0.0, 1.0, 1.0, 0.0], left=0.0, right=0.0)
        heading = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)])
        # position by the midpoint heading of each step (second order in ds)
        hm = 0.5 * (heading[1:] + heading[:-1])
        x = np.concatenate([[0.0], np.cumsum(np.cos(hm) * ds)])
        y = np.concatenate([[0.0], np.cumsum(np.sin(hm) * ds)])
        return cls(corners, ds, s, x, y, heading, kappa, patch)

    def lookup(self, s):
        """(x, y, heading, curvature) at stations ``s`` (scalar or array), linear on the grid, and
        straight beyond the last point."""
        s = np.asarray(s, dtype=float)
        q = np.clip(s / self.ds, 0.0, self.s.size - 1.000001)
        i = q.astype(int)
        f = q - i
        row = self.table[:, i] * (1 - f) + self.table[:, i + 1] * f
        beyond = s - self.s[-1]
        over = np.maximum(beyond, 0.0)
        x = row[0] + over * np.cos(row[2])
        y = row[1] + over * np.sin(row[2])
        return x, y, row[2], np.where(beyond > 0, 0.0, row[3])


JUNCTION_RADII = (6.0, 8.0, 10.0, 12.0)  # m: urban junction turns, used in turn
BEND_RADII = (30.0, 100.0)  # m: the range of urban bends


def _corner(start: float, radius: float, angle: float, direction: int) -> Corner:
    """A corner turning ``angle``: clothoids of 0.3 angle R each side, an arc of 0.7 angle R (each
    clothoid of length T turns T/(2R), so the corner turns angle over 1.3 angle R of route)."""
    return Corner(start, 0.3 * angle * radius, 0.7 * angle * radius, radius, direction)


def _peak_lateral(s: np.ndarray, v: np.ndarray, c: Corner) -> float:
    """The reference's largest v^2 kappa over the corner (kappa ramps up and down on the clothoids)."""
    a, b = np.searchsorted(s, [c.s_start, c.s_end])
    s, v = s[a:b + 1], v[a:b + 1]
    k = np.interp(s, [c.s_start, c.s_start + c.transition, c.s_end - c.transition, c.s_end], [0, 1, 1, 0],
                  left=0, right=0) / c.radius
    return float(np.max(v * v * k)) if s.size else 0.0


def corners_for_cycle(ref: Reference, *, junction_lateral: float = 4.0, bend_lateral: float = 2.5,
                      bend_angle: float = math.pi / 4, spacing: float = 30.0, bend_gap: float = 250.0) -> list[Corner]:
    """An urban route for the cycle: a 90 degree junction turn (R 6, 8, 10, 12 m in turn) at every
    stop, centred on the stop (the car pulls away in the turn, at walking pace), kept only if the
    reference's v^2 kappa stays within ``junction_lateral``; then bends of ``bend_angle`` (R 30-100 m,
    the radius that keeps the fastest reference speed over the bend at ``bend_lateral``) in the gaps
    between them, each gap holding bends spaced ``spacing`` apart at least. Corners alternate left
    and right. Returns them ordered along the route."""
    keep = np.concatenate([[True], np.diff(ref.s) > 1e-9])
    s, v = ref.s[keep], ref.v[keep]
    stops = ref.s[ref.stop_indices()]
    junctions: list[Corner] = []
    last_end = 20.0 - spacing
    for stop in stops:
        radius = JUNCTION_RADII[len(junctions) % len(JUNCTION_RADII)]
        c = _corner(float(stop) - 0.65 * (math.pi / 2) * radius, radius, math.pi / 2, 1)
        if c.s_start < last_end + spacing or _peak_lateral(s, v, c) > junction_lateral:
            continue
        junctions.append(c)
        last_end = c.s_end
    # bends in the gaps: the radius that keeps the fastest reference speed over the bend at
    # bend_lateral (at least 30 m), where that is at most 100 m; one every bend_gap metres at most
    bends: list[Corner] = []
    edges = [20.0 - spacing] + [x for c in junctions for x in (c.s_start, c.s_end)] + [float(s[-1])]
    for a, b in zip(edges[0::2], edges[1::2]):
        pos = a + spacing
        while pos + spacing < b:
            radius = BEND_RADII[0]
            for _ in range(3):  # the extent grows with the radius: settle it
                radius = max(BEND_RADII[0], _peak_lateral(s, v, _corner(pos, radius, bend_angle, 1)) * radius / bend_lateral)
            c = _corner(pos, radius, bend_angle, 1)
            if radius <= BEND_RADII[1] and c.s_end + spacing <= b and _peak_lateral(s, v, c) <= bend_lateral * 1.001:
                bends.append(c)
                pos = c.s_end + bend_gap
            else:
                pos += spacing
    corners = sorted(junctions + bends, key=lambda c: c.s_start)
    return [replace(c, direction=1 if k % 2 == 0 else -1) for k, c in enumerate(corners)]


def split_mu_patch(ref: Reference, corners: list[Corner], mu_low: float, mu_high: float,
                   low_side: str = "left") -> tuple[int, Patch]:
    """The split-friction patch: in the corner nearest the middle of the route that the cycle
    drives through from a stop (the car pulls away inside the corner, the case of the exercise),
    from the stop to the end of the corner. Returns (corner index, patch)."""
    if not corners:
        raise ValueError("the cycle has no corner (no slow stretch long enough)")
    stops = ref.s[(ref.v <= 1e-3)]
    mid = 0.5 * ref.s[-1]
    best, best_d = None, float("inf")
    for k, c in enumerate(corners):
        inside = stops[(stops > c.s_start + c.transition) & (stops < c.s_end - c.transition)]
        if inside.size == 0:
            continue
        d = abs(c.s_start - mid)
        if d < best_d:
            best, best_d = k, d
    if best is None:  # no corner with a stop: the middle one, from its arc on
        best = min(range(len(corners)), key=lambda k: abs(corners[k].s_start - mid))
        begin = corners[best].s_start + corners[best].transition
    else:
        c = corners[best]
        inside = stops[(stops > c.s_start + c.transition) & (stops < c.s_end - c.transition)]
        begin = float(inside.max()) - 1.0
    c = corners[best]
    left, right = (mu_low, mu_high) if low_side == "left" else (mu_high, mu_low)
    return best, Patch(begin, c.s_end, left, right)
