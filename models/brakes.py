"""Air-brake system of a two-axle truck: axle brake gains, threshold, pressure lag, rear valves.

Units: pressures in bar (gauge) as on every brake data sheet and in the regulation; forces in N.
Physics only (no pydantic); bad values raise ValueError naming the field.

Axle brake force at the road (the KTH course model, braking-regulations.md section 4):
    T_i = G_i * max(p_i - p_0, 0)
G_i is the axle's *brake gain* (N of road braking force per bar above the threshold p_0, the
push-out pressure of the chamber springs). The front chambers get the demand p; the rear chambers
get the valve's output p_2 = valve(p, sensed rear axle load).

Valves (the valve senses the *static* rear axle load, e.g. through the suspension deflection; the
dynamic load transfer while braking is not sensed -- real valves damp their linkage):
- ``NoValve``:            p_2 = p
- ``ProportionalValve``:  p_2 = i(P_2) p, i linear in the sensed load between (P_2u, i_u) and
                          (P_2l, i_l), clipped to [min, max] of the two (reference section 5 V1).
- ``KneePointValve``:     p_2 = p for p <= p_k, p_2 = p_k + r (p - p_k) above; the cut-in pressure
                          p_k(P_2) is linear in the sensed load between (P_2u, p_ku) and (P_2l, p_kl)
                          (reference section 5 V2).
Pressure build-up: first-order lag dp/dt = (p_cmd - p)/tau (``lag_step``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def _interp_clipped(load: float, load_a: float, value_a: float, load_b: float, value_b: float) -> float:
    if load_b == load_a:
        return value_a
    t = (load - load_a) / (load_b - load_a)
    t = min(1.0, max(0.0, t))
    return value_a + t * (value_b - value_a)


def _check_loads(name: str, low: float, high: float) -> None:
    if not (low > 0 and high > 0):
        raise ValueError(f"{name}: calibration loads must be > 0, got {low}, {high}")
    if not (high > low):
        raise ValueError(f"{name}: load_laden ({high}) must be greater than load_unladen ({low})")


@dataclass(frozen=True)
class NoValve:
    kind: str = "none"

    def output(self, p_in, rear_load: float):
        return p_in

    def breakpoints(self, rear_load: float) -> list[float]:
        return []


@dataclass(frozen=True)
class ProportionalValve:
    """p_2 = i(P_2) p with i interpolated in the sensed rear axle load (N)."""

    ratio_unladen: float
    ratio_laden: float
    load_unladen: float
    load_laden: float
    kind: str = "proportional"

    def __post_init__(self) -> None:
        for name in ("ratio_unladen", "ratio_laden"):
            v = getattr(self, name)
            if not (0.0 < v <= 1.0):
                raise ValueError(f"{name} must be in (0, 1], got {v}")
        _check_loads("ProportionalValve", self.load_unladen, self.load_laden)

    def ratio(self, rear_load: float) -> float:
        return _interp_clipped(rear_load, self.load_unladen, self.ratio_unladen, self.load_laden, self.ratio_laden)

    def output(self, p_in, rear_load: float):
        return self.ratio(rear_load) * p_in

    def breakpoints(self, rear_load: float) -> list[float]:
        return []


@dataclass(frozen=True)
class KneePointValve:
    """p_2 = p up to the cut-in p_k(P_2), then p_k + r (p - p_k)."""

    knee_unladen: float  # bar
    knee_laden: float  # bar
    ratio: float  # slope above the knee
    load_unladen: float
    load_laden: float
    kind: str = "knee"

    def __post_init__(self) -> None:
        for name in ("knee_unladen", "knee_laden"):
            v = getattr(self, name)
            if not (v >= 0.0):
                raise ValueError(f"{name} must be >= 0 bar, got {v}")
        if not (0.0 <= self.ratio <= 1.0):
            raise ValueError(f"ratio must be in [0, 1], got {self.ratio}")
        _check_loads("KneePointValve", self.load_unladen, self.load_laden)

    def knee(self, rear_load: float) -> float:
        return _interp_clipped(rear_load, self.load_unladen, self.knee_unladen, self.load_laden, self.knee_laden)

    def output(self, p_in, rear_load: float):
        pk = self.knee(rear_load)
        if isinstance(p_in, np.ndarray):
            return np.where(p_in <= pk, p_in, pk + self.ratio * (p_in - pk))
        return p_in if p_in <= pk else pk + self.ratio * (p_in - pk)

    def breakpoints(self, rear_load: float) -> list[float]:
        return [self.knee(rear_load)]


Valve = NoValve | ProportionalValve | KneePointValve


@dataclass(frozen=True)
class BrakeSystem:
    """Axle gains (N/bar at the road), threshold (bar), full-application pressure (bar), valve."""

    front_gain: float
    rear_gain: float
    threshold: float = 0.3
    max_pressure: float = 7.0
    valve: Valve = NoValve()
    time_constant: float = 0.25  # s, first-order pressure lag

    def __post_init__(self) -> None:
        if not (self.front_gain > 0):
            raise ValueError(f"front_gain must be > 0 N/bar, got {self.front_gain}")
        if not (self.rear_gain > 0):
            raise ValueError(f"rear_gain must be > 0 N/bar, got {self.rear_gain}")
        if not (0.0 <= self.threshold < self.max_pressure):
            raise ValueError(f"threshold must be in [0, max_pressure), got {self.threshold}")
        if not (self.time_constant > 0):
            raise ValueError(f"time_constant must be > 0 s, got {self.time_constant}")

    def rear_pressure(self, p_in, rear_load: float):
        return self.valve.output(p_in, rear_load)

    def axle_forces(self, p_in, rear_load: float):
        """(T_1, T_2): road braking forces (N, >= 0) for the demand ``p_in`` (bar, scalar or array)."""
        p2 = self.rear_pressure(p_in, rear_load)
        if isinstance(p_in, np.ndarray):
            return (self.front_gain * np.maximum(p_in - self.threshold, 0.0),
                    self.rear_gain * np.maximum(p2 - self.threshold, 0.0))
        return (self.front_gain * max(p_in - self.threshold, 0.0), self.rear_gain * max(p2 - self.threshold, 0.0))

    def pressure_kinks(self, rear_load: float) -> list[float]:
        """Demand pressures strictly inside (0, p_max) where T_1(p) or T_2(p) changes slope: the
        threshold on the front, where the rear pressure reaches the threshold, the valve's knee."""
        kinks = [self.threshold] + self.valve.breakpoints(rear_load)
        if isinstance(self.valve, ProportionalValve):
            kinks.append(self.threshold / self.valve.ratio(rear_load))
        elif isinstance(self.valve, KneePointValve):
            pk = self.valve.knee(rear_load)
            if pk < self.threshold and self.valve.ratio > 0:
                kinks.append(pk + (self.threshold - pk) / self.valve.ratio)
        return sorted({float(k) for k in kinks if 0.0 < k < self.max_pressure})

    def pressure_grid(self, rear_load: float, n: int = 1201) -> np.ndarray:
        """Demand pressures 0..p_max including every kink of T_1(p), T_2(p) (so linear
        interpolation between grid points is exact)."""
        grid = np.linspace(0.0, self.max_pressure, n)
        return np.unique(np.concatenate([grid, np.asarray(self.pressure_kinks(rear_load), dtype=float)]))


def lag_step(p: float, p_cmd: float, dt: float, tau: float) -> float:
    """Exact step of dp/dt = (p_cmd - p)/tau over dt with p_cmd held constant."""
    return p_cmd + (p - p_cmd) * math.exp(-dt / tau)


def kth_brake_gain(chamber_force_6_1bar: float, dynamic_radius: float,
                   torque_factor: float = 3.95, threshold: float = 0.3) -> float:
    """The KTH course gain: F_ch(6.1 bar) * 3.95 m / (r_dyn * (6.1 - p_0)) in N/bar at the road."""
    return chamber_force_6_1bar * torque_factor / (dynamic_radius * (6.1 - threshold))


#: KTH-course chamber force at 6.1 bar by chamber type (braking-regulations.md section 4, [C2]).
CHAMBER_FORCE_6_1BAR = {14: 4500.0, 16: 5700.0, 20: 7000.0, 24: 8200.0, 27: 9700.0}
