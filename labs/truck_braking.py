"""Truck braking lab: axle scales, a brake design checked against ECE R13, lock-up simulation.

Physics lives in ``models`` (pitch-plane truck, planar truck, tyres, brakes, regulations); this module
only declares parameters, inputs, experiments and tasks, and turns model output into a Result.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from typing import Literal

import numpy as np
from pydantic import model_validator
from scipy.signal import lfilter

from labs.base import (TEXTS_DIR, Animation, Dataset, DesignGrade, Experiment, ExperimentInputs, Lab, Metric,
                       MetricSpec, ParameterSet, Plot, Result, Series, SignalSpec, Table, Task, param,
                       with_estimates)
from models.brakes import (CHAMBER_FORCE_6_1BAR, BrakeSystem, KneePointValve, NoValve, ProportionalValve,
                           kth_brake_gain, lag_step)
from models.regulations import adhesion_curves, check_compliance, load_rules, mfdd
from models.tyres import CombinedSlipTyre
from models.vehicles.truck_pitch import PitchTruck
from models.vehicles.truck_planar import SIGNALS, BrakingManoeuvre, PlanarTruck, simulate_braking

LoadState = Literal["laden", "unladen"]
STATES: tuple[LoadState, LoadState] = ("laden", "unladen")

# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


class TruckBrakingParameters(ParameterSet):
    """A 4x2 truck. Ranges keep axle loads within EU limits (18 t, 10 t front, 11.5 t driven rear)
    for every combination: rear share of 18 t <= 0.639, front share <= 0.556 for L in 4.2..5.0 m."""

    wheelbase: float = param(4.5, unit="m", description="wheelbase L", gt=2.5, le=7.0, gen=(4.2, 5.0, 0.05), symbol="L")
    tyre_radius: float = param(0.5, unit="m", description="dynamic tyre radius", gt=0.3, le=0.7,
                               gen=(0.47, 0.52, 0.005), symbol="r")
    mass_unladen: float = param(8500.0, unit="kg", description="total mass, unladen (driver on board)", gt=2000, le=18000,
                                gen=(7000, 9000, 50), hidden=True, symbol="m_u")
    mass_laden: float = param(18000.0, unit="kg", description="total mass, laden", gt=2000, le=40000,
                              gen=(16000, 18000, 50), hidden=True, symbol="m_l")
    cg_x_unladen: float = param(1.694, unit="m", description="front axle to CoG, unladen", gt=0, le=7.0,
                                gen=(1.5, 1.85, 0.01), hidden=True, symbol="l_{1,u}")
    cg_x_laden: float = param(2.75, unit="m", description="front axle to CoG, laden", gt=0, le=7.0,
                              gen=(2.25, 2.65, 0.01), hidden=True, symbol="l_{1,l}")
    cg_height_unladen: float = param(0.95, unit="m", description="CoG height, unladen", gt=0.6, le=3.0,
                                     gen=(0.85, 1.05, 0.01), hidden=True, symbol="h_u")
    cg_height_laden: float = param(1.40, unit="m", description="CoG height, laden", gt=0.6, le=3.0,
                                   gen=(1.2, 1.5, 0.01), hidden=True, symbol="h_l")
    road_mu_peak: float = param(0.8, unit="-", description="road adhesion, peak", gt=0.1, le=1.2,
                                gen=(0.75, 0.9, 0.01), symbol="\\mu_p")
    road_mu_slide: float = param(0.65, unit="-", description="road adhesion, locked wheel sliding", gt=0.05, le=1.2,
                                 gen=(0.6, 0.7, 0.01), symbol="\\mu_s")
    yaw_inertia_unladen: float = param(40000.0, unit="kg m^2", description="yaw moment of inertia, unladen",
                                       gt=1000, le=1e6, symbol="I_{z,u}")
    yaw_inertia_laden: float = param(90000.0, unit="kg m^2", description="yaw moment of inertia, laden",
                                     gt=1000, le=1e6, symbol="I_{z,l}")
    cornering_coefficient: float = param(6.0, unit="1/rad", description="axle cornering stiffness per newton of axle load",
                                         ge=3.0, le=15.0, symbol="C_\\alpha/N")
    pressure_time_constant: float = param(0.25, unit="s", description="brake pressure build-up time constant", gt=0.01,
                                          le=2.0, symbol="\\tau")
    track: float = param(2.05, unit="m", description="track width (animation and brake imbalance)", gt=1.0, le=3.0)
    scale_resolution: float = param(10.0, unit="kg", description="axle scale resolution", ge=0.0, le=500.0,
                                    teacher_set=True)
    scale_noise: float = param(5.0, unit="kg", description="axle scale noise (standard deviation)", ge=0.0, le=500.0,
                               teacher_set=True)

    @model_validator(mode="after")
    def _consistent(self):
        for s in STATES:
            if not getattr(self, f"cg_x_{s}") < self.wheelbase:
                raise ValueError(f"cg_x_{s} must be less than the wheelbase ({self.wheelbase} m)")
        if not self.road_mu_slide < 0.99 * self.road_mu_peak:
            raise ValueError("road_mu_slide must be below 0.99 * road_mu_peak")
        if not self.mass_laden > self.mass_unladen:
            raise ValueError("mass_laden must be greater than mass_unladen")
        return self


def _state(p: TruckBrakingParameters, s: str) -> tuple[float, float, float]:
    return getattr(p, f"mass_{s}"), getattr(p, f"cg_x_{s}"), getattr(p, f"cg_height_{s}")


def _rear_loads(p: TruckBrakingParameters, g: float) -> tuple[float, float]:
    """Static rear axle loads (unladen, laden) in N: the valve's two calibration points."""
    return tuple(m * g * l1 / p.wheelbase for m, l1, _ in (_state(p, "unladen"), _state(p, "laden")))  # type: ignore


# --------------------------------------------------------------------------------------------
# Inputs
# --------------------------------------------------------------------------------------------


class AxleScalesInputs(ExperimentInputs):
    load_state: LoadState = param("laden", unit="-", description="load state")
    acceleration: float = param(0.0, unit="m/s^2", description="constant acceleration (+ forward, - braking, 0 standstill)",
                                ge=-1.5, le=1.5)


class BrakeDesignInputs(ExperimentInputs):
    front_brake_gain: float = param(11169.0, unit="N/bar", description="front axle road braking force per bar above the threshold",
                                    gt=0.0, le=100000.0)
    rear_brake_gain: float = param(11169.0, unit="N/bar", description="rear axle road braking force per bar above the threshold",
                                   gt=0.0, le=100000.0)
    threshold_pressure: float = param(0.3, unit="bar", description="threshold (push-out) pressure", ge=0.0, le=2.0)
    valve: Literal["none", "proportional", "knee"] = param("none", unit="-", description="rear load-sensing valve")
    rear_ratio_unladen: float = param(1.0, unit="-", description="proportional valve: rear pressure ratio at the unladen rear load",
                                      gt=0.0, le=1.0)
    rear_ratio_laden: float = param(1.0, unit="-", description="proportional valve: rear pressure ratio at the laden rear load",
                                    gt=0.0, le=1.0)
    knee_pressure_unladen: float = param(7.0, unit="bar", description="knee-point valve: cut-in pressure at the unladen rear load",
                                         ge=0.0, le=10.0)
    knee_pressure_laden: float = param(7.0, unit="bar", description="knee-point valve: cut-in pressure at the laden rear load",
                                       ge=0.0, le=10.0)
    knee_ratio: float = param(1.0, unit="-", description="knee-point valve: slope of the rear pressure above the cut-in",
                              ge=0.0, le=1.0)
    max_pressure: float = param(7.0, unit="bar", description="full-application pressure", gt=1.0, le=10.0)

    @model_validator(mode="after")
    def _threshold_below_max(self):
        if not self.threshold_pressure < self.max_pressure:
            raise ValueError("threshold_pressure must be below max_pressure")
        return self


_HOW = {"mass": "axle scales at standstill: m = (W1 + W2)/g",
        "cg_x": "axle scales at standstill: l1 = L W2/(W1 + W2)",
        "cg_height": "axle scales accelerating and braking: h = L (W2 - W2,0)/(m a)"}


def _estimate(kind: str, state: str, unit: str, what: str, **bounds):
    # the check uses this value, the grade the real truck (said in the lab text)
    return param(None, unit=unit, description=f"your measured {what}, {state} ({_HOW[kind]})", **bounds)


class BrakeDesignCheckInputs(BrakeDesignInputs):
    """The brake-design experiment's inputs: the design plus the truck as the student measured it.

    Why: the check's curves, pressures and margins are functions of the masses and CoG positions; computed
    from the true (hidden) truck they would give them back exactly (m = (gain_f + gain_r)(p_full - p_0)/(z g)
    from the braking rate at full pressure), bypassing the scales' resolution and noise. Bounds are those
    of the parameters. Omitted (None) = the true value where it is not hidden (sandbox, teachers)."""

    mass_unladen_estimate: float | None = _estimate("mass", "unladen", "kg", "total mass", gt=2000, le=18000)
    mass_laden_estimate: float | None = _estimate("mass", "laden", "kg", "total mass", gt=2000, le=40000)
    cg_x_unladen_estimate: float | None = _estimate("cg_x", "unladen", "m", "front axle to CoG distance", gt=0, le=7.0)
    cg_x_laden_estimate: float | None = _estimate("cg_x", "laden", "m", "front axle to CoG distance", gt=0, le=7.0)
    cg_height_unladen_estimate: float | None = _estimate("cg_height", "unladen", "m", "CoG height", gt=0.6, le=3.0)
    cg_height_laden_estimate: float | None = _estimate("cg_height", "laden", "m", "CoG height", gt=0.6, le=3.0)


# estimate input -> the hidden parameter it stands in for (Experiment.estimates)
BRAKE_ESTIMATES = {f"{q}_{s}_estimate": f"{q}_{s}" for s in STATES for q in ("mass", "cg_x", "cg_height")}


class StraightBrakingInputs(BrakeDesignInputs):
    load_state: LoadState = param("unladen", unit="-", description="load state")
    initial_speed: float = param(60.0, unit="km/h", description="initial speed", gt=5.0, le=120.0)
    demand_kind: Literal["step", "ramp"] = param("step", unit="-", description="pressure demand shape")
    demand_pressure: float = param(7.0, unit="bar", description="demanded pressure (step height or ramp end)", ge=0.0, le=10.0)
    ramp_time: float = param(1.0, unit="s", description="ramp: time to reach the demanded pressure", gt=0.0, le=10.0)
    initial_yaw_rate: float = param(0.01, unit="rad/s", description="disturbance: initial yaw rate", ge=-0.5, le=0.5)
    steer_pulse: float = param(0.0, unit="deg", description="disturbance: road-wheel steer pulse", ge=-10.0, le=10.0)
    steer_pulse_start: float = param(0.5, unit="s", description="steer pulse start", ge=0.0, le=20.0)
    steer_pulse_duration: float = param(0.2, unit="s", description="steer pulse duration", gt=0.0, le=5.0)
    brake_imbalance: float = param(0.0, unit="%", description="disturbance: left/right brake imbalance (+ = left stronger)",
                                   ge=-20.0, le=20.0)
    steer_step: float = param(0.0, unit="deg", description="driver: road-wheel steer step (to test steerability)",
                              ge=-10.0, le=10.0)
    steer_step_time: float = param(1.0, unit="s", description="time of the steer step", ge=0.0, le=20.0)
    duration: float = param(10.0, unit="s", description="longest simulated time", gt=0.5, le=20.0)


def brake_system(d: BrakeDesignInputs, p: TruckBrakingParameters, g: float) -> BrakeSystem:
    P2u, P2l = _rear_loads(p, g)
    if d.valve == "proportional":
        valve = ProportionalValve(d.rear_ratio_unladen, d.rear_ratio_laden, P2u, P2l)
    elif d.valve == "knee":
        valve = KneePointValve(d.knee_pressure_unladen, d.knee_pressure_laden, d.knee_ratio, P2u, P2l)
    else:
        valve = NoValve()
    return BrakeSystem(d.front_brake_gain, d.rear_brake_gain, d.threshold_pressure, d.max_pressure, valve,
                       p.pressure_time_constant)


def _seed(*models) -> int:
    blob = json.dumps([m.model_dump(mode="json") for m in models], sort_keys=True).encode()
    return int.from_bytes(hashlib.sha256(blob).digest()[:8], "little")


# --------------------------------------------------------------------------------------------
# Experiment: axle scales
# --------------------------------------------------------------------------------------------


def pitch_truck(p: TruckBrakingParameters, state: str) -> PitchTruck:
    m, l1, h = _state(p, state)
    return PitchTruck(mass=m, cg_x=l1, cg_height=h, wheelbase=p.wheelbase, tyre_radius=p.tyre_radius)


def _scale(value_n: float, g: float, resolution: float, noise: float, rng: np.random.Generator) -> float:
    kg = value_n / g + (rng.normal(0.0, noise) if noise > 0 else 0.0)
    if resolution > 0:
        kg = round(kg / resolution) * resolution
    return kg * g


def _scale_signal(values_n: np.ndarray, g: float, resolution: float, noise: float,
                  rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """A load history as an axle scale shows it: one noise draw for the run (the scale's zero error) and
    its resolution. Returns (signal in N, the offset in kg). Why: an exact load history gives the hidden
    mass and CoG to the last digit (m = (W1 + W2)/g at rest), bypassing the errors the teacher set; the
    offset is drawn once, not per sample, so averaging a signal does not remove it."""
    offset = float(rng.normal(0.0, noise)) if noise > 0 else 0.0
    kg = np.asarray(values_n, dtype=float) / g + offset
    if resolution > 0:
        kg = np.round(kg / resolution) * resolution
    return kg * g, offset


def run_axle_scales(p: TruckBrakingParameters, i: AxleScalesInputs, progress) -> Result:
    truck = pitch_truck(p, i.load_state)
    g = truck.g
    t, y, W1, W2, acc = truck.simulate(i.acceleration)
    progress(0.9)
    settled = t >= t[-1] - 1.0
    rng = np.random.default_rng(_seed(p, i))
    # the reading and the plotted history carry the same scale error (one offset per axle and run)
    W1, off1 = _scale_signal(W1, g, p.scale_resolution, p.scale_noise, rng)
    W2, off2 = _scale_signal(W2, g, p.scale_resolution, p.scale_noise, rng)
    w1 = _scale(float(np.mean(W1[settled])), g, p.scale_resolution, 0.0, rng)
    w2 = _scale(float(np.mean(W2[settled])), g, p.scale_resolution, 0.0, rng)
    a_meas = round(float(np.mean(acc[settled])), 2)
    res = Result(
        metrics={
            "axle_load_front": Metric(w1, "N", "front axle load (scale)", f"{w1 / g:.0f} kg on the scale"),
            "axle_load_rear": Metric(w2, "N", "rear axle load (scale)", f"{w2 / g:.0f} kg on the scale"),
            "measured_acceleration": Metric(a_meas, "m/s^2", "measured acceleration (0.01 m/s^2 resolution)"),
        },
        datasets=[Dataset("time", Series("time", "s", t), [
            Series("axle_load_front", "N", W1, "front axle load"),
            Series("axle_load_rear", "N", W2, "rear axle load"),
            Series("acceleration", "m/s^2", acc, "acceleration"),
            Series("pitch", "rad", y[1], "body pitch (+ nose down)"),
            Series("heave", "m", y[0] - y[0][0], "body heave"),
        ], label=i.load_state)],
    )
    res.messages.append(
        f"Scale resolution {p.scale_resolution:g} kg, noise {p.scale_noise:g} kg (set by the teacher); the readings are "
        "averaged over the last second, after the pitch motion settled.")
    return res


# --------------------------------------------------------------------------------------------
# Experiment: brake design (compliance check)
# --------------------------------------------------------------------------------------------


def compliance(p: TruckBrakingParameters, d: BrakeDesignInputs):
    rules = load_rules()
    brakes = brake_system(d, p, rules.g)
    out = {}
    for s in STATES:
        m, l1, h = _state(p, s)
        out[s] = check_compliance(brakes, m, l1, h, p.wheelbase, p.road_mu_peak, rules)
    return brakes, rules, out


def run_brake_design(p: TruckBrakingParameters, d: BrakeDesignCheckInputs, progress) -> Result:
    # the truck as the student measured it (their estimates; the true values only where none is given,
    # which the service allows only where they are not hidden): nothing below sees a hidden value
    p = with_estimates(p, d, BRAKE_ESTIMATES)
    brakes, r, checks = compliance(p, d)
    res = Result()
    rows = []
    all_pass = True
    for s in STATES:
        m, l1, h = _state(p, s)
        z_max_full = adhesion_curves(brakes, m, l1, h, p.wheelbase, r.g, np.zeros(1)).z_max
        z = np.linspace(0.0, min(1.0, max(z_max_full, 0.01)), 401)
        c = adhesion_curves(brakes, m, l1, h, p.wheelbase, r.g, z)
        nan = np.full_like(z, np.nan)
        in_a = (z >= r.a_z_at_k_min) & (z <= r.a_z_max)
        in_band = (z >= r.band_z_min) & (z <= r.band_z_max)
        in_rear = (z >= r.rear_z0) & (z <= r.rear_upper_z)
        res.datasets.append(Dataset(f"adhesion_{s}", Series("z", "-", z, "braking rate"), [
            Series("f1", "-", c.f1, "front adhesion utilised"),
            Series("f2", "-", c.f2, "rear adhesion utilised"),
            Series("ideal", "-", z, "ideal distribution (f1 = f2 = z)"),
            Series("limit_braking_rate", "-", np.where(in_a, r.braking_rate_limit(z), nan), "line (A): (z + 0.07)/0.85"),
            Series("band_upper", "-", np.where(in_band, z + r.band, nan), "k = z + 0.08"),
            Series("band_lower", "-", np.where(in_band, z - r.band, nan), "k = z - 0.08"),
            Series("limit_rear", "-", np.where(in_rear, r.rear_line(z), nan), "rear line (B')"),
            Series("pressure_front", "bar", c.p_front, "front pressure"),
            Series("pressure_rear", "bar", c.p_rear, "rear pressure (after the valve)"),
        ], label=s))
        for cr in checks[s]:
            all_pass &= cr.passed
            res.metrics[f"{s}_{cr.name}_pass"] = Metric(cr.passed, "-", f"{s}: {cr.name} passed", cr.detail)
            res.metrics[f"{s}_{cr.name}_margin"] = Metric(
                cr.margin if math.isfinite(cr.margin) else None, "m/s^2" if cr.name == "type0" else "-",
                f"{s}: {cr.name} margin (>= 0 passes)")
            res.metrics[f"{s}_{cr.name}_failing_z"] = Metric(
                "; ".join(f"{a:.3f}-{b:.3f}" for a, b in cr.failing_ranges) or "none", "-",
                f"{s}: z ranges where {cr.name} fails")
            rows.append([s, cr.name, cr.passed, cr.margin if math.isfinite(cr.margin) else None,
                         "; ".join(f"{a:.3f}-{b:.3f}" for a, b in cr.failing_ranges), cr.detail])
        res.metrics[f"{s}_z_full_pressure"] = Metric(z_max_full, "-", f"{s}: braking rate at full pressure")
    res.metrics["all_pass"] = Metric(bool(all_pass), "-", "design passes every condition laden and unladen")
    res.tables.append(Table("conditions", ["load_state", "condition", "passed", "margin", "failing_z", "detail"],
                            ["-", "-", "-", "-", "-", "-"], rows))
    return res


# --------------------------------------------------------------------------------------------
# Experiment: straight braking
# --------------------------------------------------------------------------------------------


def planar_truck(p: TruckBrakingParameters, state: str) -> PlanarTruck:
    m, l1, h = _state(p, state)
    tyre = CombinedSlipTyre(p.road_mu_peak, p.road_mu_slide, 0.12, p.cornering_coefficient)
    return PlanarTruck(mass=m, cg_x=l1, cg_height=h, wheelbase=p.wheelbase,
                       yaw_inertia=getattr(p, f"yaw_inertia_{state}"), tyre_radius=p.tyre_radius,
                       front_tyre=tyre, rear_tyre=tyre, track=p.track)


def simulate_straight(p: TruckBrakingParameters, i: StraightBrakingInputs, progress=None):
    r = load_rules()
    brakes = brake_system(i, p, r.g)
    return simulate_braking(planar_truck(p, i.load_state), brakes, manoeuvre(i), progress=progress), r


def manoeuvre(i: StraightBrakingInputs) -> BrakingManoeuvre:
    return BrakingManoeuvre(
        initial_speed=i.initial_speed / 3.6, demand_pressure=min(i.demand_pressure, i.max_pressure),
        demand_kind=i.demand_kind, ramp_time=i.ramp_time, initial_yaw_rate=i.initial_yaw_rate,
        steer_pulse=math.radians(i.steer_pulse), steer_pulse_start=i.steer_pulse_start,
        steer_pulse_duration=i.steer_pulse_duration, steer_step=math.radians(i.steer_step),
        steer_step_time=i.steer_step_time, brake_imbalance=i.brake_imbalance / 100.0, t_end=i.duration)


def run_straight_braking(p: TruckBrakingParameters, i: StraightBrakingInputs, progress) -> Result:
    run, r = simulate_straight(p, i, progress)
    sig = dict(run.signals)
    # axle loads and road braking forces as measured, with the scales' resolution and one offset per run:
    # exact, the loads at t = 0 give mass and CoG and (force_front + force_rear)/deceleration the mass
    # to the kilogram, bypassing the measurement errors the teacher set
    rng = np.random.default_rng(_seed(p, i))
    for name in ("load_front", "load_rear", "force_front", "force_rear"):
        sig[name], _ = _scale_signal(sig[name], r.g, p.scale_resolution, p.scale_noise, rng)
    units = {n: (u, lab) for n, u, lab in SIGNALS}
    series = [Series(n, units[n][0], sig[n], units[n][1]) for n, _, _ in SIGNALS]
    series.append(Series("speed_kmh", "km/h", sig["speed"] * 3.6, "speed"))
    series.append(Series("yaw_deg", "deg", np.degrees(sig["yaw"]), "yaw angle"))
    d_m = mfdd(sig["speed"] * 3.6, sig["distance"], i.initial_speed, r)
    v = i.initial_speed
    t0 = r.raw["type0"]
    s_max = t0["distance_speed_coeff"]["value"] * v + v**2 / t0["distance_speed2_divisor"]["value"]
    res = Result(
        metrics={
            "stopping_distance": Metric(run.stopping_distance, "m", "stopping distance (from the brake demand)",
                                        "" if run.stopped else "the truck did not stop within the simulated time"),
            "mfdd": Metric(d_m, "m/s^2", "mean fully developed deceleration (R13 Annex 4)",
                           "" if d_m is not None else "speed did not fall to 10 % of the initial speed"),
            "first_locked_axle": Metric(run.first_locked_axle, "-", "first axle to lock (front, rear, both, none)"),
            "max_yaw_angle": Metric(float(np.degrees(np.max(np.abs(sig["yaw"])))), "deg", "largest yaw angle"),
            "stop_time": Metric(run.stop_time, "s", "time to standstill"),
            "lock_time_front": Metric(run.first_lock["front"], "s", "front axle first locked"),
            "lock_time_rear": Metric(run.first_lock["rear"], "s", "rear axle first locked"),
            "regulation_distance": Metric(s_max, "m", "R13 Type-0 distance limit 0.15 v + v^2/130 (at this speed)"),
        },
        datasets=[Dataset("time", Series("time", "s", run.t), series, label=i.load_state,
                          meta={"wheelbase": p.wheelbase, "track": p.track})],
    )
    return res


# --------------------------------------------------------------------------------------------
# Output sizes (Experiment.output_points), so the service refuses a run over VDLAB_MAX_OUTPUT_POINTS
# before simulating it. Axle scales and the brake-design check are exact (fixed grids); straight
# braking is a lower bound: its run ends when the truck stops, which only the simulation knows.
# --------------------------------------------------------------------------------------------

AXLE_SCALES_SAMPLES = 551  # PitchTruck.simulate: 0..5.5 s at 100 Hz
AXLE_SCALES_COLUMNS = 1 + 5  # time, two axle loads, acceleration, pitch, heave
ADHESION_SAMPLES = 401  # braking rates z of each adhesion curve
ADHESION_COLUMNS = 1 + 9  # z and nine series, per load state
STRAIGHT_COLUMNS = 1 + len(SIGNALS) + 2  # time, the model's signals, speed in km/h and yaw in degrees
# The shortest stop below is a bound of the model's own discrete steps; the margin covers what it leaves
# out (the linearly implicit wheel step's error, the rotating frame's discrete update of the speed).
STOP_TIME_MARGIN = 0.98


def axle_scales_points(p: TruckBrakingParameters, i: AxleScalesInputs) -> int:
    return AXLE_SCALES_SAMPLES * AXLE_SCALES_COLUMNS


def brake_design_points(p: TruckBrakingParameters, i: BrakeDesignCheckInputs) -> int:
    return len(STATES) * ADHESION_SAMPLES * ADHESION_COLUMNS


def shortest_stop_steps(p: TruckBrakingParameters, i: StraightBrakingInputs) -> int | None:
    """A lower bound of the model step at which straight braking can stop, None if it cannot stop
    within the simulated time.

    Always: the speed falls at most at the friction limit mu_peak (N_front + N_rear)/m (each axle's
    combined-slip force is at most mu_peak times its load). When the truck runs straight (no yaw rate,
    no brake imbalance, no steering: it never yaws), also at most by the brakes' impulse so far: the
    chamber pressures as the model builds them (lag, valve), of which a rolling wheel passes on at most
    its brake torque (slowing the wheel itself takes the rest). The best split, brakes up to one step and
    friction after it, is the bound. Why not always: a yawing truck (any yaw rate, imbalance or steer)
    can spin and slide sideways, and then it stops on friction far sooner than its brakes alone would
    stop it (weak brakes and 0.5 rad/s initial yaw rate: in less than half the time)."""
    r = load_rules()
    truck = planar_truck(p, i.load_state)
    man = manoeuvre(i)
    m, l1, h, L = truck.mass, truck.cg_x, truck.cg_height, truck.wheelbase
    mu = truck.front_tyre.mu_peak
    if mu * h >= L:
        return 0  # no friction limit on the deceleration (the rear axle would lift): no bound but the start
    # the deceleration's limit, with the load on the front axle growing as the truck brakes (the rear
    # axle's load cannot fall below zero)
    a_max = mu * r.g * max(1.0, (L - l1) / (L - mu * h))
    n = int(round(man.t_end / man.dt))
    k = np.arange(n + 1)
    lost = a_max * man.dt * k  # the most speed lost by step k: at the friction limit
    if man.initial_yaw_rate == 0.0 and man.brake_imbalance == 0.0 and man.steer_pulse == 0.0 and man.steer_step == 0.0:
        brakes = brake_system(i, p, r.g)
        demand = np.array([man.demand(t) for t in k * man.dt])  # the model's demand at each step
        a = lag_step(1.0, 0.0, man.dt, brakes.time_constant)  # the model's own step: p -> pd + (p - pd) a
        # the model's chamber pressures from 0, a step per sample: p[k+1] = pd[k] + (p[k] - pd[k]) a
        front = lfilter([0.0, 1.0 - a], [1.0, -a], demand)
        rear = lfilter([0.0, 1.0 - a], [1.0, -a], brakes.valve.output(demand, truck.static_rear_load))
        force = (brakes.front_gain * np.maximum(front - brakes.threshold, 0.0)
                 + brakes.rear_gain * np.maximum(rear - brakes.threshold, 0.0))
        impulse = np.concatenate([[0.0], np.cumsum(force[:-1]) * man.dt / m])  # speed lost to the brakes by step k
        # brakes up to step j, friction from j to k, for the best j <= k
        lost = np.minimum(lost, np.minimum.accumulate(impulse - a_max * man.dt * k) + a_max * man.dt * k)
    can_stop = np.flatnonzero((man.initial_speed - lost < man.v_stop) & (k > 0))  # the model's stop test
    if can_stop.size == 0:
        return None
    return int(can_stop[0] * STOP_TIME_MARGIN)


def straight_braking_points(p: TruckBrakingParameters, i: StraightBrakingInputs) -> int:
    """Exact when the truck cannot stop in the simulated time, else a lower bound (see shortest_stop_steps)."""
    man = manoeuvre(i)
    stop = shortest_stop_steps(p, i)
    steps = int(round(man.t_end / man.dt)) if stop is None else stop
    return (steps // max(1, man.output_every) + 1) * STRAIGHT_COLUMNS  # a row every output_every steps from 0


# --------------------------------------------------------------------------------------------
# Tasks
# --------------------------------------------------------------------------------------------


def reference_design(p: TruckBrakingParameters) -> BrakeDesignInputs:
    """An example passing design: type-24 chambers (KTH gain), a proportional valve whose unladen
    ratio is chosen for the largest smallest margin; other chamber pairs are tried if needed.

    Searched once per parameter set: the brake-design and the stopping-distance references both need it
    (each of a set's reference answers searched it again: half of a first open's seconds)."""
    return _reference_design_of(p.model_dump_json()).model_copy()


@functools.lru_cache(maxsize=16)
def _reference_design_of(parameters_json: str) -> BrakeDesignInputs:
    p = TruckBrakingParameters.model_validate_json(parameters_json)
    best, best_key = None, None
    for front, rear in ((24, 24), (24, 20), (27, 24), (27, 20), (20, 20), (24, 16), (27, 27)):
        g1 = round(kth_brake_gain(CHAMBER_FORCE_6_1BAR[front], p.tyre_radius), 0)
        g2 = round(kth_brake_gain(CHAMBER_FORCE_6_1BAR[rear], p.tyre_radius), 0)
        for il in (1.0, 0.9, 0.8, 0.7):
            for iu in np.round(np.arange(0.2, il + 1e-9, 0.05), 2):
                d = BrakeDesignInputs(front_brake_gain=g1, rear_brake_gain=g2, valve="proportional",
                                      rear_ratio_unladen=float(iu), rear_ratio_laden=il, max_pressure=7.0)
                _, _, checks = compliance(p, d)
                flat = [c for s in STATES for c in checks[s]]
                n_pass = sum(c.passed for c in flat)
                worst = min(c.margin if c.name != "type0" else c.margin / 10 for c in flat)
                key = (n_pass, worst)
                if best_key is None or key > best_key:
                    best, best_key = d, key
        if best_key and best_key[0] == 6:
            return best
    return best  # type: ignore[return-value]


def grade_design(p: TruckBrakingParameters, d: BrakeDesignInputs) -> DesignGrade:
    _, _, checks = compliance(p, d)
    items = []
    n = sum(len(checks[s]) for s in STATES)
    for s in STATES:
        for c in checks[s]:
            ranges = "; ".join(f"{a:.3f}-{b:.3f}" for a, b in c.failing_ranges)
            items.append({"name": f"{s}: {c.name}", "passed": bool(c.passed), "weight": 1.0 / n,
                          "detail": c.detail + (f" (fails at z {ranges})" if ranges else "")})
    score = sum(it["weight"] for it in items if it["passed"])
    return DesignGrade(score=round(float(score), 12), checks=items)


STOP_CASE = dict(load_state="laden", initial_speed=60.0, demand_kind="step", initial_yaw_rate=0.0)
STOP_RTOL = 0.05


class StoppingDistanceAnswer(BrakeDesignInputs):
    """The answer of the stopping-distance task: the design the student braked with, and the distance."""

    stopping_distance: float = param(..., unit="m", description="stopping distance you measured with this design",
                                     gt=0.0, le=1000.0)


def _stop_inputs(d: BrakeDesignInputs) -> StraightBrakingInputs:
    design = BrakeDesignInputs.model_validate(d.model_dump(include=set(BrakeDesignInputs.model_fields)))
    return StraightBrakingInputs(**design.model_dump(), **STOP_CASE, demand_pressure=design.max_pressure)


def stopping_distance_of(p: TruckBrakingParameters, d: BrakeDesignInputs) -> float | None:
    """Stopping distance of design ``d`` in the task's case (the same run as the straight-braking experiment)."""
    run, _ = simulate_straight(p, _stop_inputs(d))
    return run.stopping_distance


def grade_stopping_distance(p: TruckBrakingParameters, a: StoppingDistanceAnswer) -> DesignGrade:
    """Re-simulates the student's own design and compares the stated distance (one check, 5 %)."""
    v = STOP_CASE["initial_speed"]
    t0 = load_rules().raw["type0"]
    s_max = t0["distance_speed_coeff"]["value"] * v + v**2 / t0["distance_speed2_divisor"]["value"]
    s = stopping_distance_of(p, a)
    if s is None:
        return DesignGrade(score=0.0, checks=[{
            "name": "stopping distance", "passed": False, "weight": 1.0,
            "detail": "with this design the truck does not stop within the simulated time: raise the gains or the pressure"}])
    off = (a.stopping_distance - s) / s
    ok = abs(off) <= STOP_RTOL
    legal = "within" if s <= s_max else "beyond"
    return DesignGrade(score=1.0 if ok else 0.0, checks=[{
        "name": "stopping distance", "passed": ok, "weight": 1.0,
        "detail": f"you gave {a.stopping_distance:.2f} m; this design stops in {s:.2f} m ({off * 100:+.1f} %, "
                  f"tolerance {STOP_RTOL * 100:.0f} %); that is {legal} the R13 Type-0 limit {s_max:.1f} m"}])


def reference_stopping_distance(p: TruckBrakingParameters) -> StoppingDistanceAnswer:
    """An example answer for teachers: the reference design and its distance."""
    d = reference_design(p)
    return StoppingDistanceAnswer(**d.model_dump(), stopping_distance=stopping_distance_of(p, d))


def _mass_ref(s):
    return lambda p: getattr(p, f"mass_{s}")


def _cgx_ref(s):
    return lambda p: getattr(p, f"cg_x_{s}")


def _cgh_ref(s):
    return lambda p: getattr(p, f"cg_height_{s}")


TASKS: list[Task] = []
for _s in STATES:
    TASKS += [
        Task(f"mass_{_s}", f"Total mass of the {_s} truck, from the axle scales.", unit="kg", rtol=0.005,
             reference=_mass_ref(_s), hint="$m = (W_1 + W_2)/g$ at standstill."),
        Task(f"cg_x_{_s}", f"Distance from the front axle to the CoG of the {_s} truck.", unit="m", rtol=0.0, atol=0.02,
             reference=_cgx_ref(_s), hint="$l_1 = L\\,W_2/(W_1 + W_2)$ at standstill."),
        Task(f"cg_height_{_s}", f"CoG height of the {_s} truck, from readings at standstill and at constant acceleration.",
             unit="m", rtol=0.06, reference=_cgh_ref(_s),
             hint="$h = L\\,(W_2 - W_{2,0})/(m\\,a)$. Use the largest accelerations, both signs, and average: the scale "
                  "resolution and the body's pitch both disturb the small load transfer."),
    ]
TASKS += [
    Task("brake_design", "Design the brake system (gains, threshold, valve, full pressure) so that the truck meets "
         "ECE R13 laden and unladen: braking rate, lock sequence (or its alternative), Type-0 deceleration.",
         kind="design", design_inputs=BrakeDesignInputs, grade_design=grade_design, reference=reference_design,
         weight=3.0),
    Task("stopping_distance", "Stopping distance from 60 km/h, laden, step to full pressure (your design's "
         "max pressure), no disturbance, with a brake design of your own: give the design you ran and the distance. "
         "The grader re-runs your design (5 % tolerance).",
         kind="design", unit="m", design_inputs=StoppingDistanceAnswer, grade_design=grade_stopping_distance,
         reference=reference_stopping_distance),
]


# --------------------------------------------------------------------------------------------
# The lab
# --------------------------------------------------------------------------------------------

_ADHESION_PLOTS = [
    Plot(id=f"adhesion_{s}", title=f"Adhesion utilisation, {s}", dataset=f"adhesion_{s}",
         y=["f1", "f2", "ideal", "limit_braking_rate", "band_upper", "band_lower", "limit_rear"])
    for s in STATES
]

class TruckBrakingLab(Lab):
    """The lab, whose notes for teachers also list the R13 numbers the data file marks unconfirmed
    (teachers judge how far to trust them; students never get this section)."""

    def texts(self) -> dict[str, str]:
        texts = super().texts()
        unconfirmed = load_rules().unconfirmed()
        if unconfirmed:
            texts["teachers"] = (texts.get("teachers", "") + "\nNot confirmed from the official R13 text (see "
                                 "`models/data/ece_r13.json` for the sources): "
                                 + ", ".join(f"`{u}`" for u in unconfirmed) + ".\n")
        return texts


LAB = TruckBrakingLab(
    id="truck-braking",
    title="Truck braking: axle scales, brake design to ECE R13, lock-up",
    summary="Find a 4x2 truck's mass and centre of gravity on virtual axle scales, design its brakes with a "
            "load-sensing valve to pass ECE R13 laden and unladen, and see why the rear wheels must not lock first.",
    # 2: measured axle loads and braking forces (cached version-1 runs had them exact);
    # 3: the brake-design check computes with the student's estimates of the hidden masses and CoG
    version="3",
    parameters=TruckBrakingParameters,
    experiments=[
        Experiment(
            id="axle-scales", title="Axle scales",
            description="Weigh both axles at standstill or while the truck accelerates or brakes at a constant rate.",
            inputs=AxleScalesInputs, run=run_axle_scales, output_points=axle_scales_points,
            signals=[SignalSpec("axle_load_front", "N"), SignalSpec("axle_load_rear", "N"),
                     SignalSpec("acceleration", "m/s^2"), SignalSpec("pitch", "rad"), SignalSpec("heave", "m")],
            metrics=[MetricSpec("axle_load_front", "N"), MetricSpec("axle_load_rear", "N"),
                     MetricSpec("measured_acceleration", "m/s^2")],
            plots=[Plot(id="loads", title="Axle loads", dataset="time", y=["axle_load_front", "axle_load_rear"],
                        y2=["acceleration"]),
                   Plot(id="pitch", title="Body pitch", dataset="time", y=["pitch"])],
            duration=lambda i: 5.5,
        ),
        Experiment(
            id="brake-design", title="Brake design check (ECE R13)",
            description="Adhesion utilisation f1(z), f2(z) laden and unladen against the regulation's corridor, "
                        "with pass/fail, margins and failing z ranges per condition.",
            inputs=BrakeDesignCheckInputs, run=run_brake_design, estimates=BRAKE_ESTIMATES,
            output_points=brake_design_points,
            signals=[SignalSpec("f1", "-"), SignalSpec("f2", "-"), SignalSpec("ideal", "-")],
            metrics=[MetricSpec(f"{s}_{c}_pass", "-") for s in STATES for c in ("braking_rate", "lock_sequence", "type0")]
            + [MetricSpec("all_pass", "-")],
            plots=_ADHESION_PLOTS + [
                Plot(id=f"pressures_{s}", title=f"Pressures, {s}", dataset=f"adhesion_{s}",
                     y=["pressure_front", "pressure_rear"]) for s in STATES],
        ),
        Experiment(
            id="straight-braking", title="Straight braking",
            description="Brake from speed with your design and a small disturbance; see which axle locks first.",
            inputs=StraightBrakingInputs, run=run_straight_braking, output_points=straight_braking_points,
            signals=[SignalSpec(n, u, lab) for n, u, lab in SIGNALS],
            metrics=[MetricSpec("stopping_distance", "m"), MetricSpec("mfdd", "m/s^2"),
                     MetricSpec("first_locked_axle", "-"), MetricSpec("max_yaw_angle", "deg")],
            plots=[Plot(id="speed", title="Speed and deceleration", dataset="time", y=["speed"], y2=["deceleration"]),
                   Plot(id="wheels", title="Wheel speeds", dataset="time", y=["omega_front", "omega_rear"]),
                   Plot(id="slips", title="Slips", dataset="time", y=["slip_front", "slip_rear"]),
                   Plot(id="loads", title="Axle loads", dataset="time", y=["load_front", "load_rear"]),
                   Plot(id="pressures", title="Pressures", dataset="time",
                        y=["pressure_demand", "pressure_front", "pressure_rear"]),
                   Plot(id="yaw", title="Yaw", dataset="time", y=["yaw_deg"], y2=["yaw_rate"]),
                   Plot(id="path", title="Path", dataset="time", x="x", y=["y"])],
            animation=Animation(kind="vehicle-topview", dataset="time",
                                signals={"x": "x", "y": "y", "yaw": "yaw", "wheel_locked_front": "locked_front",
                                         "wheel_locked_rear": "locked_rear", "speed": "speed"},
                                options={"wheelbase": 4.5, "track": 2.05}),
            duration=lambda i: float(i.duration),
        ),
    ],
    tasks=TASKS,
    text_file=TEXTS_DIR / "truck-braking.md",
    diagram=[
        {"id": "pedal", "kind": "source", "label": "pressure demand"},
        {"id": "valve", "kind": "valve", "label": "load-sensing valve"},
        {"id": "front_brakes", "kind": "brake", "label": "front brakes"},
        {"id": "rear_brakes", "kind": "brake", "label": "rear brakes"},
        {"id": "tyres", "kind": "tyre", "label": "combined-slip tyres"},
        {"id": "truck", "kind": "vehicle", "label": "4x2 truck"},
    ],
)
