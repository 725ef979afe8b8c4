"""Handling lab: linearise a 31-state car, identify a bicycle model by virtual experiments, compare
both over frequency and speed, and close a preview-driver loop around the car.

Physics lives in ``models`` (``vehicles.handling_car``, ``vehicles.bicycle``, ``preview_driver``,
``linear``, ``magic_formula``); this module declares parameters, experiments and tasks and turns the
model output into a Result. The course's exercise is section 5 of the paper in ``shared/seed``.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from typing import Annotated

import numpy as np
from pydantic import Field, model_validator

from labs.base import (TEXTS_DIR, Animation, Dataset, Experiment, ExperimentInputs, Lab, Matrix, Metric, MetricSpec,
                       ParameterSet, Plot, Result, Series, SignalSpec, Table, Task, param)
from models.linear import bode, dc_gain, eigen, low_frequency_delay, subsystem
from models.preview_driver import PreviewDriver, closed_loop, loop_poles
from models.vehicles.bicycle import STATES as BICYCLE_STATES
from models.vehicles.bicycle import Bicycle
from models.vehicles.handling_car import (N_STATES, VARIANT_EFFECTS, WHEELS, CarParameters, OperatingPoint, linearise_car,
                                          simulate, trim_car, variant)

G = 9.81

# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


class HandlingParameters(ParameterSet):
    """A small compact car (front-wheel drive). Axle positions, tyre cornering stiffness and the
    steering ratio are hidden: students find them by experiment."""

    wheelbase: float = param(2.55, unit="m", description="wheelbase L", ge=2.2, le=3.0, gen=(2.45, 2.65, 0.01),
                             symbol="L")
    sprung_mass: float = param(1100.0, unit="kg", description="sprung mass (body)", ge=700, le=2000,
                               gen=(1000, 1200, 10), symbol="m_s")
    sprung_yaw_inertia: float = param(1700.0, unit="kg m^2", description="yaw moment of inertia of the sprung body "
                                      "about its own centre of gravity", ge=800, le=4000, gen=(1500, 1900, 10),
                                      symbol="J_{z,s}")
    unsprung_mass_front: float = param(40.0, unit="kg", description="unsprung mass per front wheel (at the front axle, "
                                       "half a track from the centre line)", ge=15, le=80, symbol="m_{u,f}")
    unsprung_mass_rear: float = param(35.0, unit="kg", description="unsprung mass per rear wheel (at the rear axle, "
                                      "half a track from the centre line)", ge=15, le=80, symbol="m_{u,r}")
    track_front: float = param(1.48, unit="m", description="front track", ge=1.2, le=1.8, symbol="t_f")
    track_rear: float = param(1.46, unit="m", description="rear track", ge=1.2, le=1.8, symbol="t_r")
    sprung_cg_to_front: float = param(1.00, unit="m", description="front axle to the sprung body's centre of gravity",
                                      ge=0.6, le=2.0, gen=(0.92, 1.12, 0.01), hidden=True, symbol="f_s")
    steering_ratio: float = param(16.0, unit="-", description="steering ratio (steering-wheel to road-wheel angle)",
                                  ge=10.0, le=25.0, gen=(14.0, 19.0, 0.1), hidden=True, symbol="i_s")
    cornering_scale_front: float = param(1.0, unit="-", description="front tyres' cornering stiffness factor",
                                         ge=0.6, le=1.4, gen=(0.88, 1.12, 0.01), hidden=True, symbol="k_{C,f}")
    cornering_scale_rear: float = param(1.0, unit="-", description="rear tyres' cornering stiffness factor",
                                        ge=0.6, le=1.4, gen=(0.88, 1.12, 0.01), hidden=True, symbol="k_{C,r}")
    task_speed: float = param(30.0, unit="m/s", description="speed of the tasks (teacher's speed)", ge=10.0, le=45.0,
                              teacher_set=True, symbol="v_T")
    task_steering_angle: float = param(10.0, unit="deg", description="steering-wheel angle of the steady-cornering task",
                                       ge=1.0, le=30.0, teacher_set=True)
    task_driver_lag: float = param(0.05, unit="s", description="driver lag of the closed-loop tasks", ge=0.0, le=0.3,
                                   teacher_set=True, symbol="T_L")

    @model_validator(mode="after")
    def _cg_inside(self):
        if not 0.25 * self.wheelbase < self.sprung_cg_to_front < 0.75 * self.wheelbase:
            raise ValueError("sprung_cg_to_front must lie between 25 % and 75 % of the wheelbase")
        return self


# a yaw-rate gain is yaw rate per steering-wheel angle: (rad/s)/rad, not the bare 1/s it reduces to; the
# grader reads its angles as cancelling ((deg/s)/deg, rad/s/rad and 1/s are the same number, (deg/s)/rad
# is converted), so the unit changed from 1/s without moving any stored reference answer
YAW_GAIN_UNIT = "(rad/s)/rad"


def car_parameters(p: HandlingParameters, road_mu: float = 1.0, off: tuple[str, ...] = ()) -> CarParameters:
    """The model's car for a parameter set, with the effects named in ``off`` switched off (a model variant)."""
    return variant(CarParameters(wheelbase=p.wheelbase, sprung_mass=p.sprung_mass, sprung_yaw_inertia=p.sprung_yaw_inertia,
                         unsprung_mass_front=p.unsprung_mass_front, unsprung_mass_rear=p.unsprung_mass_rear,
                         track_front=p.track_front, track_rear=p.track_rear, sprung_cg_to_front=p.sprung_cg_to_front,
                         steering_ratio=p.steering_ratio, cornering_scale_front=p.cornering_scale_front,
                         cornering_scale_rear=p.cornering_scale_rear, road_mu=road_mu), off)


def _key(p: HandlingParameters) -> str:
    return json.dumps(p.model_dump(mode="json"), sort_keys=True)


@lru_cache(maxsize=64)
def _straight(key: str, speed: float, off: tuple[str, ...]) -> OperatingPoint:
    return trim_car(car_parameters(HandlingParameters.model_validate_json(key), off=off), speed)


def straight(p: HandlingParameters, speed: float, off: tuple[str, ...] = ()) -> OperatingPoint:
    return _straight(_key(p), float(speed), tuple(sorted(off)))


@lru_cache(maxsize=64)
def _linear(key: str, speed: float, off: tuple[str, ...]):
    return linearise_car(_straight(key, speed, off))


def linear_car(p: HandlingParameters, speed: float, off: tuple[str, ...] = ()):
    return _linear(_key(p), float(speed), tuple(sorted(off)))


def cornering(p: HandlingParameters, speed: float, steering_deg: float) -> OperatingPoint:
    op = trim_car(car_parameters(p), speed, math.radians(steering_deg), guess=straight(p, speed))
    if not op.trim.success:  # a large angle: walk there from smaller ones
        guess = straight(p, speed)
        for frac in (0.25, 0.5, 0.75, 1.0):
            guess = trim_car(car_parameters(p), speed, math.radians(steering_deg * frac), guess=guess)
        op = guess
    return op


# --------------------------------------------------------------------------------------------
# Inputs
# --------------------------------------------------------------------------------------------

Speed = Annotated[float, Field(ge=5.0, le=50.0)]
PreviewTime = Annotated[float, Field(ge=0.1, le=2.0)]


class ModelVariantInputs(ExperimentInputs):
    """Which effects the complex model keeps (a model variant, models.vehicles.handling_car.variant): switch
    one off to see by experiment what it adds, e.g. to the phase lag against the bicycle model."""

    tyre_relaxation: bool = Field(True, description="tyre relaxation: the tyres build their forces over a "
                                  "relaxation length (off: the forces follow the slip at once)")
    steering_compliance: bool = Field(True, description="steering compliance: the road wheels sit behind a steering "
                                      "stiffness and damping (off: a rigid steering)")
    roll_steer: bool = Field(True, description="roll steer: toe changes with wheel travel (off: no toe change)")
    roll_camber: bool = Field(True, description="roll camber: the wheels camber with the body's roll and the wheel "
                              "travel (off: the static camber only)")

    def effects_off(self) -> tuple[str, ...]:
        return tuple(e for e in VARIANT_EFFECTS if not getattr(self, e))

    def variant_label(self) -> str:
        off = self.effects_off()
        return "" if not off else " without " + ", ".join(e.replace("_", " ") for e in off)


class StraightInputs(ExperimentInputs):
    speed: float = param(20.0, unit="m/s", description="forward speed", ge=1.0, le=50.0)


class CorneringInputs(ExperimentInputs):
    speed: float = param(30.0, unit="m/s", description="forward speed", ge=5.0, le=50.0)
    steering_wheel_angle: float = param(10.0, unit="deg", description="constant steering-wheel angle (+ = left)",
                                        ge=-90.0, le=90.0)


class SineSteerInputs(ExperimentInputs):
    speed: float = param(10.0, unit="m/s", description="initial forward speed (the car coasts)", ge=2.0, le=20.0)
    amplitude: float = param(30.0, unit="deg", description="steering-wheel angle amplitude", gt=0.0, le=180.0)
    frequency: float = param(0.5, unit="Hz", description="steering frequency", gt=0.0, le=3.0)
    road_mu: float = param(0.01, unit="-", description="road friction (scales the tyres' grip)", ge=0.005, le=1.2)
    duration: float = param(4.0, unit="s", description="simulated time", gt=0.5, le=10.0)


class _StepSteerFields(ExperimentInputs):
    speed: float = param(30.0, unit="m/s", description="initial forward speed", ge=5.0, le=45.0)
    steering_wheel_angle: float = param(20.0, unit="deg", description="step height (+ = left)", ge=-120.0, le=120.0)
    step_time: float = param(0.5, unit="s", description="time of the step", ge=0.0, le=5.0)
    ramp_time: float = param(0.1, unit="s", description="time the steering wheel takes to turn", ge=0.0, le=1.0)
    duration: float = param(5.0, unit="s", description="simulated time", gt=0.5, le=10.0)


class StepSteerInputs(ModelVariantInputs, _StepSteerFields):
    """The variant's fields come last (pydantic orders the fields of the later base first)."""


class FrequencyInputs(ExperimentInputs):
    omega_min: float = param(0.1, unit="rad/s", description="lowest frequency of the Bode diagram", gt=0.0, le=10.0)
    omega_max: float = param(200.0, unit="rad/s", description="highest frequency of the Bode diagram", ge=1.0, le=2000.0)
    points: int = param(300, unit="-", description="frequency points (log spaced)", ge=20, le=2000)

    @model_validator(mode="after")
    def _range(self):
        if not self.omega_max > self.omega_min:
            raise ValueError("omega_max must be above omega_min")
        return self

    def omega(self) -> np.ndarray:
        return np.logspace(math.log10(self.omega_min), math.log10(self.omega_max), self.points)


class _LineariseFields(FrequencyInputs):
    speed: float = param(30.0, unit="m/s", description="speed of the straight-ahead operating point", ge=5.0, le=50.0)


class LineariseInputs(ModelVariantInputs, _LineariseFields):
    """The variant's fields come last (pydantic orders the fields of the later base first)."""


class _BicycleFields(FrequencyInputs):
    mass: float = param(1250.0, unit="kg", description="m: total mass", gt=100.0, le=5000.0, symbol="m")
    yaw_inertia: float = param(2000.0, unit="kg m^2", description="J_z: yaw inertia (sprung body plus unsprung parts)",
                               gt=100.0, le=20000.0, symbol="J_z")
    front_distance: float = param(1.0, unit="m", description="f: centre of gravity to front axle", gt=0.1, le=5.0,
                                  symbol="f")
    rear_distance: float = param(1.5, unit="m", description="b: centre of gravity to rear axle", gt=0.1, le=5.0,
                                 symbol="b")
    front_stiffness: float = param(60000.0, unit="N/rad", description="C12: front axle cornering stiffness", gt=1000.0,
                                   le=1e6, symbol="C_{12}")
    rear_stiffness: float = param(65000.0, unit="N/rad", description="C34: rear axle cornering stiffness", gt=1000.0,
                                  le=1e6, symbol="C_{34}")
    steering_ratio: float = param(16.0, unit="-", description="i_s: steering ratio", gt=1.0, le=50.0, symbol="i_s")
    speeds: list[Speed] = Field(default_factory=lambda: [20.0, 30.0], min_length=1, max_length=5,
                                description="speeds to compare at (m/s, 5..50, at most 5)")


class BicycleInputs(ModelVariantInputs, _BicycleFields):
    """The variant's fields come last (pydantic orders the fields of the later base first)."""


class DriverLoopInputs(FrequencyInputs):
    speed: float = param(30.0, unit="m/s", description="speed", ge=5.0, le=50.0)
    preview_times: list[PreviewTime] = Field(default_factory=lambda: [0.8, 0.4, 0.2], min_length=1, max_length=6,
                                             description="preview times T_p to overlay (s, 0.1..2, at most 6)")
    driver_steering_ratio: float = param(19.0, unit="-", description="the steering ratio the driver assumes", gt=1.0,
                                         le=50.0)
    driver_lag: float = param(0.05, unit="s", description="driver lag T_L (0: none)", ge=0.0, le=0.5)


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------

WHEEL_LABEL = {"fl": "front left", "fr": "front right", "rl": "rear left", "rr": "rear right"}


def _wheel_metrics(res: Result, name: str, values: np.ndarray, unit: str, label: str) -> None:
    for k, w in enumerate(WHEELS):
        res.metrics[f"{name}_{w}"] = Metric(float(values[k]), unit, f"{label}, {WHEEL_LABEL[w]}")


def _trim_metric(op: OperatingPoint) -> Metric:
    return Metric(op.trim.residual, "-", "trim residual max |dx/dt| (SI units)",
                  "" if op.trim.success else "above the 1e-8 target: the steady state is not exact")


def _bode_series(prefix: str, b, label: str) -> list[Series]:
    return [Series(f"{prefix}_magnitude", "dB", b.magnitude_db, f"|{label}|"),
            Series(f"{prefix}_phase", "deg", b.phase_deg, f"phase of {label}")]


def _pole_dataset(name: str, values: np.ndarray, label: str) -> Dataset:
    return Dataset(name, Series("real_part", "1/s", values.real, "real part"),
                   [Series("imaginary_part", "rad/s", values.imag, "imaginary part")], label=label)


def _state_space_matrices(sys, suffix: str = "") -> list[Matrix]:
    tag = f":{suffix}" if suffix else ""
    x, u, y = list(sys.state_labels), list(sys.input_labels), list(sys.output_labels)
    return [Matrix(f"A{tag}", sys.A, x, x), Matrix(f"B{tag}", sys.B, x, u), Matrix(f"C{tag}", sys.C, y, x),
            Matrix(f"D{tag}", sys.D, y, u)]


def _vehicle_outputs(sys):
    """The exported linear car: input steering-wheel angle, outputs yaw rate and lateral acceleration."""
    return subsystem(sys, ["steering_wheel_angle"], ["yaw_rate", "lateral_acceleration"])


# "Departs", measurably: the two responses differ by the same relative amount DEPARTURE_ERROR in
# either part of H = |H| e^{j phi}. A phase error of 1 deg is a 1.75 % error of H, the same as a
# magnitude error of 20 log10(1.0175) = 0.15 dB; both are about the line width on a Bode plot
# spanning 340 deg and 75 dB. The course (paper 5.3) sees the phase part from about 1 rad/s and
# the magnitude from about 4 rad/s.
PHASE_DEPARTURE_DEG = 1.0
DEPARTURE_ERROR = math.radians(PHASE_DEPARTURE_DEG)
MAGNITUDE_DEPARTURE_DB = 20 * math.log10(1 + DEPARTURE_ERROR)


def phase_parting_frequency(omega: np.ndarray, phase_a: np.ndarray, phase_b: np.ndarray, limit: float = 10.0):
    """The lowest frequency where |phase_a - phase_b| reaches ``limit`` degrees (linear interpolation)."""
    return departure_frequency(omega, phase_a - phase_b, limit)


def departure_frequency(omega: np.ndarray, difference: np.ndarray, limit: float):
    """The lowest frequency where |difference| reaches ``limit`` (interpolated in log frequency), or
    None if it stays below over the range."""
    diff = np.abs(difference)
    above = np.flatnonzero(diff >= limit)
    if above.size == 0:
        return None
    i = above[0]
    if i == 0:
        return float(omega[0])
    # interpolate in log frequency between the two samples around the crossing
    w0, w1, d0, d1 = math.log(omega[i - 1]), math.log(omega[i]), diff[i - 1], diff[i]
    return float(math.exp(w0 + (limit - d0) / (d1 - d0) * (w1 - w0)))


# --------------------------------------------------------------------------------------------
# Experiments
# --------------------------------------------------------------------------------------------


def run_straight(p: HandlingParameters, i: StraightInputs, progress) -> Result:
    op = straight(p, i.speed)
    info = op.info
    res = Result()
    _wheel_metrics(res, "normal_force", info["Fz"], "N", "tyre normal force")
    res.metrics["drive_torque"] = Metric(op.car.drive_torque, "N m", "drive torque holding the speed (front axle)")
    res.metrics["trim_residual"] = _trim_metric(op)
    res.tables.append(Table("wheels", ["wheel", "normal_force"], ["-", "N"],
                            [[WHEEL_LABEL[w], float(info["Fz"][k])] for k, w in enumerate(WHEELS)]))
    return res


# Steady cornering gives every angle in rad beside the yaw rate in rad/s: what a student does with it is
# the course's bicycle formulas, alpha_f = delta - beta - f r/v and C = F_y/alpha in N/rad (the tasks'
# unit), which take radians; beta in degrees beside r in rad/s invited a factor 57.3 in f r/v. The
# time histories (step steer, sine steer) stay in degrees: they are read off plots, not put into formulas.
# The steering-wheel angle is set in degrees (as the teacher's task angle is).
CORNERING_ANGLE_UNIT = "rad"


def run_cornering(p: HandlingParameters, i: CorneringInputs, progress) -> Result:
    op = cornering(p, i.speed, i.steering_wheel_angle)
    info = op.info
    vx, vy, r = op.x[:3]
    res = Result()
    _wheel_metrics(res, "lateral_force", info["Fy"], "N", "tyre lateral force (wheel axes)")
    _wheel_metrics(res, "normal_force", info["Fz"], "N", "tyre normal force")
    _wheel_metrics(res, "road_wheel_angle", info["delta"], CORNERING_ANGLE_UNIT, "road-wheel angle")
    res.metrics["body_slip_angle"] = Metric(math.atan2(vy, vx), CORNERING_ANGLE_UNIT, "body slip angle beta at the CG")
    res.metrics["yaw_rate"] = Metric(float(r), "rad/s", "yaw rate")
    res.metrics["lateral_acceleration"] = Metric(float(vx * r), "m/s^2", "lateral acceleration v r")
    res.metrics["speed"] = Metric(float(vx), "m/s", "forward speed")
    res.metrics["roll_angle"] = Metric(float(op.x[3]), CORNERING_ANGLE_UNIT, "body roll angle")
    res.metrics["trim_residual"] = _trim_metric(op)
    res.tables.append(Table("wheels", ["wheel", "lateral_force", "normal_force", "road_wheel_angle"],
                            ["-", "N", "N", CORNERING_ANGLE_UNIT],
                            [[WHEEL_LABEL[w], float(info["Fy"][k]), float(info["Fz"][k]),
                              float(info["delta"][k])] for k, w in enumerate(WHEELS)]))
    if abs(vx * r) > 3.0:
        res.messages.append(f"Lateral acceleration {vx * r:.2f} m/s^2 is beyond the tyres' linear range (about 3 m/s^2): "
                            "cornering stiffnesses found here are secant values.")
    return res


def _sine_amplitude(t: np.ndarray, y: np.ndarray, freq: float) -> float:
    """Amplitude of the fundamental by least squares over whole periods at the end of the record."""
    period = 1.0 / freq
    whole = math.floor((t[-1] - t[0]) / period - 1.0)  # skip the first period (start transient)
    keep = t >= t[-1] - whole * period if whole >= 1 else np.ones(t.size, bool)
    w = 2 * math.pi * freq
    M = np.column_stack([np.sin(w * t[keep]), np.cos(w * t[keep]), np.ones(keep.sum())])
    coef, *_ = np.linalg.lstsq(M, y[keep], rcond=None)
    return float(math.hypot(coef[0], coef[1]))


def sine_steer_samples(i: SineSteerInputs) -> int:
    """Output samples of a sine-steer run: 100 per period, 201..2001 (shared by the run and its output size)."""
    return int(min(2001, max(201, 100 * i.duration * i.frequency + 1)))


def step_steer_samples(i: StepSteerInputs) -> int:
    """Output samples of a step-steer run: 50 per second, at most 1001."""
    return int(min(1001, 50 * i.duration + 1))


def run_sine_steer(p: HandlingParameters, i: SineSteerInputs, progress) -> Result:
    op = straight(p, i.speed)
    amp = math.radians(i.amplitude)
    w = 2 * math.pi * i.frequency
    n = sine_steer_samples(i)
    tr = simulate(op, lambda t: amp * math.sin(w * t), i.duration, n_out=n, road_mu=i.road_mu, drive_torque=0.0,
                  progress=progress)
    delta = np.degrees(tr.info["delta"])
    sw = np.degrees(tr.steering_wheel_angle)
    mean_front = 0.5 * (delta[0] + delta[1])
    res = Result(datasets=[Dataset("time", Series("time", "s", tr.t), [
        Series("steering_wheel_angle", "deg", sw, "steering-wheel angle"),
        Series("road_wheel_angle_fl", "deg", delta[0], "road-wheel angle, front left"),
        Series("road_wheel_angle_fr", "deg", delta[1], "road-wheel angle, front right"),
        Series("road_wheel_angle_mean", "deg", mean_front, "mean front road-wheel angle"),
        Series("lateral_force_fl", "N", tr.info["Fy"][0], "lateral force, front left"),
        Series("yaw_rate", "rad/s", tr.x[2], "yaw rate"),
    ])])
    res.metrics["steering_wheel_amplitude"] = Metric(_sine_amplitude(tr.t, sw, i.frequency), "deg",
                                                     "steering-wheel angle amplitude (fitted)")
    res.metrics["road_wheel_amplitude"] = Metric(_sine_amplitude(tr.t, mean_front, i.frequency), "deg",
                                                 "mean front road-wheel angle amplitude (fitted)")
    res.metrics["largest_lateral_force"] = Metric(float(np.max(np.abs(tr.info["Fy"]))), "N",
                                                  "largest tyre lateral force during the run")
    return res


def run_step_steer(p: HandlingParameters, i: StepSteerInputs, progress) -> Result:
    op = straight(p, i.speed, i.effects_off())
    h = math.radians(i.steering_wheel_angle)
    t0, tr_ = i.step_time, i.ramp_time

    def steering(t: float) -> float:
        if t <= t0:
            return 0.0
        if tr_ <= 0 or t >= t0 + tr_:
            return h
        return h * (t - t0) / tr_

    n = step_steer_samples(i)
    tr = simulate(op, steering, i.duration, n_out=n, progress=progress)
    x = tr.x
    inf = tr.info
    series = [
        Series("steering_wheel_angle", "deg", np.degrees(tr.steering_wheel_angle), "steering-wheel angle"),
        Series("yaw_rate", "rad/s", x[2], "yaw rate"),
        Series("lateral_acceleration", "m/s^2", inf["a_y"], "lateral acceleration"),
        Series("body_slip_angle", "deg", np.degrees(np.arctan2(x[1], x[0])), "body slip angle"),
        Series("roll_angle", "deg", np.degrees(x[3]), "body roll angle (+ = left side up)"),
        Series("pitch_angle", "deg", np.degrees(x[5]), "body pitch angle (+ = nose down)"),
        # the model's heave state: the sprung CG's height from the static (straight-running) one, z up,
        # as the 3D view draws it (frontend/js/anim/car3d.js)
        Series("heave", "m", x[7], "body heave at the sprung centre of gravity (from static, + = up)"),
        Series("speed", "m/s", x[0], "forward speed"),
        Series("x", "m", tr.path["x"], "position x"),
        Series("y", "m", tr.path["y"], "position y"),
        Series("heading", "rad", tr.path["heading"], "heading"),
    ]
    for k, w in enumerate(WHEELS):
        series.append(Series(f"road_wheel_angle_{w}", "deg", np.degrees(inf["delta"][k]), f"road-wheel angle, {WHEEL_LABEL[w]}"))
    for k, w in enumerate(WHEELS):
        series.append(Series(f"normal_force_{w}", "N", inf["Fz"][k], f"normal force, {WHEEL_LABEL[w]}"))
    for k, w in enumerate(WHEELS):
        series.append(Series(f"lateral_force_{w}", "N", inf["Fy"][k], f"lateral force, {WHEEL_LABEL[w]}"))
    res = Result(datasets=[Dataset("time", Series("time", "s", tr.t), series,
                                   meta={"wheelbase": p.wheelbase, "track": p.track_front,
                                         "cg_height": car_parameters(p).sprung_cg_height})])
    r = x[2]
    final = r[-1]
    res.metrics["final_yaw_rate"] = Metric(float(final), "rad/s", "yaw rate at the end")
    res.metrics["peak_yaw_rate"] = Metric(float(r[np.argmax(np.abs(r))]), "rad/s", "largest yaw rate")
    settled = np.abs(r - final) <= 0.1 * abs(final) if final != 0 else np.ones_like(r, bool)
    late = np.flatnonzero(~settled)
    res.metrics["yaw_rate_overshoot"] = Metric(
        float(100 * (np.max(np.abs(r)) - abs(final)) / abs(final)) if final else None, "%", "yaw-rate overshoot")
    res.metrics["response_time"] = Metric(
        float(tr.t[np.argmax(np.abs(r) >= 0.9 * abs(final))] - t0) if final else None, "s",
        "time from the step to 90 % of the final yaw rate")
    res.metrics["max_roll_angle"] = Metric(float(np.degrees(np.max(np.abs(x[3])))), "deg", "largest roll angle")
    if late.size and late[-1] == r.size - 1:
        res.messages.append("The yaw rate has not settled within 10 % by the end: simulate longer.")
    return res


def run_linearise(p: HandlingParameters, i: LineariseInputs, progress) -> Result:
    op = straight(p, i.speed, i.effects_off())
    lin = linear_car(p, i.speed, i.effects_off())
    sys = _vehicle_outputs(lin.sys)
    progress(0.5)
    w = i.omega()
    br = bode(sys, w, 0, "yaw_rate")
    ba = bode(sys, w, 0, "lateral_acceleration")
    e = eigen(sys.A)
    gain = dc_gain(sys)
    res = Result(
        metrics={
            "trim_residual": _trim_metric(op),
            "states": Metric(int(sys.nstates), "-", "number of states"),
            "yaw_rate_gain": Metric(float(gain[0, 0]), YAW_GAIN_UNIT, "steady-state yaw rate / steering-wheel angle (D - C A^-1 B)"),
            "lateral_acceleration_gain": Metric(float(gain[1, 0]), "m/s^2/rad",
                                                "steady-state lateral acceleration / steering-wheel angle"),
            "yaw_rate_delay": Metric(1e3 * float(low_frequency_delay(sys)[0, 0]), "ms",
                                     "yaw rate's low-frequency group delay -dφ/dω at ω → 0 (phase ≈ -delay ω)"),
            "linearisation_error": Metric(lin.error, "-", "largest Richardson error estimate / largest entry of [A B; C D]"),
            "least_damping": Metric(float(np.min(e.damping)), "-", "smallest damping ratio of any eigenvalue"),
        },
        datasets=[Dataset("bode", Series("frequency", "rad/s", w, "angular frequency"),
                          _bode_series("yaw_rate", br, "r/δ_H") + _bode_series("lateral_acceleration", ba, "a_y/δ_H"),
                          label=f"complex {i.speed:g} m/s{i.variant_label()}"),
                  _pole_dataset("poles", e.values, f"complex {i.speed:g} m/s{i.variant_label()}")],
        matrices=_state_space_matrices(sys),
        tables=[Table("eigenvalues", ["real", "imag", "damping", "natural_frequency"], ["1/s", "rad/s", "-", "rad/s"],
                      [[float(v.real), float(v.imag), float(z), float(n)]
                       for v, z, n in zip(e.values, e.damping, e.natural_frequency)])],
    )
    res.messages.append("The linearisation downloads as dslin.mat, the file Dymola writes: MATLAB's `load dslin` "
                        "or Dymola's tloadlin read it; the state, input and output names are in xuyName.")
    return res


def student_bicycle(i: BicycleInputs) -> Bicycle:
    return Bicycle(i.mass, i.yaw_inertia, i.front_distance, i.rear_distance, i.front_stiffness, i.rear_stiffness,
                   i.steering_ratio)


def run_bicycle(p: HandlingParameters, i: BicycleInputs, progress) -> Result:
    bike = student_bicycle(i)
    w = i.omega()
    res = Result()
    rows = []
    for n, v in enumerate(i.speeds):
        lin = _vehicle_outputs(linear_car(p, v, i.effects_off()).sys)
        bs = bike.state_space(v)
        bc = [bode(lin, w, 0, out) for out in ("yaw_rate", "lateral_acceleration")]
        bb = [bode(bs, w, 0, out) for out in ("yaw_rate", "lateral_acceleration")]
        for model, (br, ba) in (("complex", bc), ("bicycle", bb)):
            res.datasets.append(Dataset("bode", Series("frequency", "rad/s", w, "angular frequency"),
                                        _bode_series("yaw_rate", br, "r/δ_H") + _bode_series("lateral_acceleration", ba, "a_y/δ_H"),
                                        label=f"{model} {v:g} m/s" + (i.variant_label() if model == "complex" else ""),
                                        meta={"model": model, "speed": v,
                                              "overlay": {"group": f"{v:g} m/s",
                                                          "dash": "solid" if model == "complex" else "dash"}}))
        res.datasets.append(_pole_dataset("poles", eigen(lin.A).values, f"complex {v:g} m/s{i.variant_label()}"))
        res.datasets.append(_pole_dataset("poles", eigen(bs.A).values, f"bicycle {v:g} m/s"))
        low = w < 1.0
        dmag = float(np.max(np.abs(bc[0].magnitude_db[low] - bb[0].magnitude_db[low]))) if low.any() else None
        part = phase_parting_frequency(w, bc[0].phase_deg, bb[0].phase_deg)
        g_b, g_c = bike.yaw_rate_gain(v), float(dc_gain(lin)[0, 0])
        tag = f"{v:g}".replace(".", "_")
        res.metrics[f"extra_yaw_rate_delay_{tag}"] = Metric(
            1e3 * float(low_frequency_delay(lin)[0, 0] - low_frequency_delay(bs)[0, 0]), "ms",
            f"the complex model's low-frequency yaw-rate group delay minus the bicycle's at {v:g} m/s "
            "(the extra phase lag per rad/s, at low frequency)")
        res.metrics[f"bicycle_yaw_rate_gain_{tag}"] = Metric(g_b, YAW_GAIN_UNIT, f"bicycle steady-state yaw-rate gain at {v:g} m/s")
        res.metrics[f"complex_yaw_rate_gain_{tag}"] = Metric(g_c, YAW_GAIN_UNIT, f"complex model's yaw-rate gain at {v:g} m/s")
        res.metrics[f"max_magnitude_difference_below_1_{tag}"] = Metric(
            dmag, "dB", f"largest |yaw-rate magnitude difference| below 1 rad/s at {v:g} m/s",
            "" if dmag is not None else "the frequency range starts above 1 rad/s")
        res.metrics[f"phase_parting_frequency_{tag}"] = Metric(
            part, "rad/s", f"lowest frequency where the yaw-rate phases differ by 10 deg at {v:g} m/s",
            "" if part is not None else "the phases stay within 10 deg over the range")
        ph_dep = departure_frequency(w, bc[0].phase_deg - bb[0].phase_deg, PHASE_DEPARTURE_DEG)
        mag_dep = departure_frequency(w, bc[0].magnitude_db - bb[0].magnitude_db, MAGNITUDE_DEPARTURE_DB)
        res.metrics[f"phase_departure_frequency_{tag}"] = Metric(
            ph_dep, "rad/s", f"lowest frequency where the yaw-rate phases differ by {PHASE_DEPARTURE_DEG:g} deg at {v:g} m/s",
            "" if ph_dep is not None else "the phases stay together over the range")
        res.metrics[f"magnitude_departure_frequency_{tag}"] = Metric(
            mag_dep, "rad/s", f"lowest frequency where the yaw-rate magnitudes differ by {MAGNITUDE_DEPARTURE_DB:.2f} dB "
            f"(the same 1.75 % error as {PHASE_DEPARTURE_DEG:g} deg of phase) at {v:g} m/s",
            "" if mag_dep is not None else "the magnitudes stay together over the range")
        rows.append([v, g_b, g_c, dmag, part])
        res.matrices += _state_space_matrices(bs, f"bicycle {v:g} m/s")
        progress((n + 1) / len(i.speeds))
    res.metrics["stability_factor"] = Metric(bike.stability_factor(), "s^2/m^2", "stability factor K of the bicycle")
    vch = bike.characteristic_speed()
    res.metrics["characteristic_speed"] = Metric(vch, "m/s", "characteristic speed 1/sqrt(K)",
                                                 "" if vch else "K <= 0: the bicycle is not understeered")
    res.tables.append(Table("speeds", ["speed", "bicycle_gain", "complex_gain", "max_dmag_below_1", "phase_parting"],
                            ["m/s", YAW_GAIN_UNIT, YAW_GAIN_UNIT, "dB", "rad/s"], rows))
    return res


def driver_loops(p: HandlingParameters, speed: float, preview_times, ratio: float, lag: float):
    veh = linear_car(p, speed).sys
    return [(tp, closed_loop(veh, speed, PreviewDriver(tp, ratio, p.wheelbase, lag))) for tp in preview_times]


def run_driver_loop(p: HandlingParameters, i: DriverLoopInputs, progress) -> Result:
    w = i.omega()
    res = Result()
    rows, pole_rows = [], []
    for tp, loop in driver_loops(p, i.speed, i.preview_times, i.driver_steering_ratio, i.driver_lag):
        b = bode(loop, w)
        lp = loop_poles(loop)
        k = int(np.argmax(b.magnitude_db))
        tag = f"{tp:g}".replace(".", "_")
        res.datasets.append(Dataset("bode", Series("frequency", "rad/s", w, "angular frequency"),
                                    [Series("magnitude", "dB", b.magnitude_db, "|y / y_ref|"),
                                     Series("phase", "deg", b.phase_deg, "phase of y / y_ref")],
                                    label=f"T_p {tp:g} s", meta={"preview_time": tp}))
        res.datasets.append(_pole_dataset("poles", lp.eigen.values, f"T_p {tp:g} s"))
        res.metrics[f"peak_magnitude_{tag}"] = Metric(float(b.magnitude_db[k]), "dB", f"resonance peak, T_p {tp:g} s",
                                                      "" if lp.stable else "the loop is unstable: the peak of its "
                                                      "frequency response does not describe a steady oscillation")
        res.metrics[f"peak_frequency_{tag}"] = Metric(float(w[k]), "rad/s", f"frequency of the peak, T_p {tp:g} s")
        res.metrics[f"damping_{tag}"] = Metric(lp.dominant_damping, "-", f"damping ratio of the dominant closed-loop "
                                               f"pole, T_p {tp:g} s")
        res.metrics[f"dominant_pole_frequency_{tag}"] = Metric(lp.dominant_frequency, "rad/s",
                                                               f"natural frequency of the dominant pole, T_p {tp:g} s")
        res.metrics[f"least_damping_{tag}"] = Metric(lp.least_damping, "-", f"least damping ratio of any closed-loop "
                                                     f"pole, T_p {tp:g} s")
        res.metrics[f"stable_{tag}"] = Metric(lp.stable, "-", f"closed loop stable, T_p {tp:g} s")
        rows.append([tp, float(b.magnitude_db[k]), float(w[k]), lp.dominant_damping, lp.dominant_frequency, lp.stable])
        for v, z, n in zip(lp.eigen.values, lp.eigen.damping, lp.eigen.natural_frequency):
            if n < 50:  # the slow poles; the full set is in the matrices
                pole_rows.append([tp, float(v.real), float(v.imag), float(z), float(n)])
        res.matrices += _state_space_matrices(loop, f"T_p {tp:g} s")
        if not lp.stable:
            res.messages.append(f"T_p = {tp:g} s: the closed loop is UNSTABLE (least damping {lp.least_damping:.3f}; "
                                f"dominant pole damping {lp.dominant_damping:.3f} at {lp.dominant_frequency:.2f} rad/s).")
    res.tables.append(Table("preview_times", ["preview_time", "peak", "peak_frequency", "damping", "pole_frequency", "stable"],
                            ["s", "dB", "rad/s", "-", "rad/s", "-"], rows))
    res.tables.append(Table("closed_loop_poles", ["preview_time", "real", "imag", "damping", "natural_frequency"],
                            ["s", "1/s", "rad/s", "-", "rad/s"], pole_rows))
    return res


# --------------------------------------------------------------------------------------------
# Output sizes (Experiment.output_points): every count is exact, as Result.n_points counts it, so
# the service refuses a run over VDLAB_MAX_OUTPUT_POINTS before simulating it. The state counts are
# the models' own: the car's N_STATES (the linearisation keeps them all), the bicycle's two, and the
# driver loop's car + heading and lateral position + the driver's lag state when it has a lag.
# --------------------------------------------------------------------------------------------

SINE_STEER_COLUMNS = 1 + 6  # time + the six series of run_sine_steer
STEP_STEER_COLUMNS = 1 + 11 + 3 * len(WHEELS)  # time + eleven body series + angle, normal and lateral force per wheel
VEHICLE_OUTPUTS = 2  # yaw rate and lateral acceleration per steering-wheel angle (_vehicle_outputs)
BODE_COLUMNS = 1 + 2 * VEHICLE_OUTPUTS  # frequency + magnitude and phase of each output


def _state_space_points(n_states: int, n_inputs: int, n_outputs: int) -> int:
    """Entries of A, B, C and D."""
    return (n_states + n_outputs) * (n_states + n_inputs)


def _pole_points(n_states: int) -> int:
    return 2 * n_states  # real and imaginary part of each eigenvalue


def no_output_points(p: HandlingParameters, i) -> int:
    return 0  # metrics and tables only (not counted): no dataset, no matrix


def sine_steer_points(p: HandlingParameters, i: SineSteerInputs) -> int:
    return sine_steer_samples(i) * SINE_STEER_COLUMNS


def step_steer_points(p: HandlingParameters, i: StepSteerInputs) -> int:
    return step_steer_samples(i) * STEP_STEER_COLUMNS


def linearise_points(p: HandlingParameters, i: LineariseInputs) -> int:
    return (i.points * BODE_COLUMNS + _pole_points(N_STATES)
            + _state_space_points(N_STATES, 1, VEHICLE_OUTPUTS))


def bicycle_points(p: HandlingParameters, i: BicycleInputs) -> int:
    n_bike = len(BICYCLE_STATES)
    per_speed = (2 * i.points * BODE_COLUMNS + _pole_points(N_STATES) + _pole_points(n_bike)  # complex and bicycle
                 + _state_space_points(n_bike, 1, VEHICLE_OUTPUTS))  # the bicycle's state space at each speed
    return len(i.speeds) * per_speed


def driver_loop_points(p: HandlingParameters, i: DriverLoopInputs) -> int:
    n_loop = N_STATES + 2 + (1 if i.driver_lag > 0 else 0)  # car, heading and lateral position, driver lag
    per_preview = i.points * 3 + _pole_points(n_loop) + _state_space_points(n_loop, 1, 1)  # frequency, magnitude, phase
    return len(i.preview_times) * per_preview


# --------------------------------------------------------------------------------------------
# Tasks: reference answers by the student's route (same experiments, same formulas)
# --------------------------------------------------------------------------------------------


def axle_distances(p: HandlingParameters) -> tuple[float, float]:
    """f and b from the four normal forces of the straight-ahead run at the task speed."""
    Fz = straight(p, p.task_speed).info["Fz"]
    m = Fz.sum() / G
    f = p.wheelbase * (Fz[2] + Fz[3]) / (m * G)
    return float(f), float(p.wheelbase - f)


def total_mass(p: HandlingParameters) -> float:
    return float(straight(p, p.task_speed).info["Fz"].sum() / G)


def effective_steering_ratio(p: HandlingParameters) -> float:
    """The sine-steer experiment at its defaults (friction 0.01), as a student runs it: steering-wheel
    amplitude over the mean front road-wheel amplitude. The little grip left twists the steering
    compliance through the trail, so this is about 1 % above the kinematic ratio."""
    return _effective_steering_ratio(_key(p))


@lru_cache(maxsize=64)
def _effective_steering_ratio(key: str) -> float:
    r = run_sine_steer(HandlingParameters.model_validate_json(key), SineSteerInputs(), lambda _f: None)
    return float(r.metric("steering_wheel_amplitude") / r.metric("road_wheel_amplitude"))


def cornering_stiffnesses(p: HandlingParameters) -> tuple[float, float]:
    """C12, C34 from steady cornering at the task speed and angle: axle forces from m a_y, slip
    angles from delta = delta_H / i_s, beta and r (compliance and roll steer end up in C12, C34)."""
    op = cornering(p, p.task_speed, p.task_steering_angle)
    vx, vy, r = op.x[:3]
    f, b = axle_distances(p)
    m = total_mass(p)
    L = p.wheelbase
    ay = vx * r
    beta = math.atan2(vy, vx)
    delta = math.radians(p.task_steering_angle) / effective_steering_ratio(p)
    C12 = m * ay * b / L / (delta - beta - f * r / vx)
    C34 = m * ay * f / L / (-beta + b * r / vx)
    return float(C12), float(C34)


def unsprung_yaw_inertia(p: HandlingParameters) -> float:
    f, b = axle_distances(p)
    return 2 * p.unsprung_mass_front * (f**2 + (p.track_front / 2) ** 2) + 2 * p.unsprung_mass_rear * (
        b**2 + (p.track_rear / 2) ** 2)


def reference_bicycle(p: HandlingParameters) -> Bicycle:
    f, b = axle_distances(p)
    C12, C34 = cornering_stiffnesses(p)
    return Bicycle(total_mass(p), p.sprung_yaw_inertia + unsprung_yaw_inertia(p), f, b, C12, C34,
                   effective_steering_ratio(p))


def reference_phase_parting(p: HandlingParameters) -> float | None:
    w = np.logspace(-1, 2.5, 700)
    lin = _vehicle_outputs(linear_car(p, p.task_speed).sys)
    bs = reference_bicycle(p).state_space(p.task_speed)
    return phase_parting_frequency(w, bode(lin, w, 0, "yaw_rate").phase_deg, bode(bs, w, 0, "yaw_rate").phase_deg)


TASK_PREVIEW_TIMES = (0.8, 0.4, 0.2)


def reference_loop_damping(tp: float):
    def ref(p: HandlingParameters) -> float:
        (_, loop), = driver_loops(p, p.task_speed, [tp], effective_steering_ratio(p), p.task_driver_lag)
        return loop_poles(loop).dominant_damping
    return ref


TASKS = [
    Task("front_distance", "$f$: distance from the centre of gravity to the front axle, from the four tyre normal "
         "forces straight ahead.", unit="m", rtol=0.0, atol=0.01, reference=lambda p: axle_distances(p)[0],
         hint="$f = L\\,(F_{z,RL} + F_{z,RR})/(m g)$, with $m g$ the sum of the four normal forces."),
    Task("rear_distance", "$b$: distance from the centre of gravity to the rear axle.", unit="m", rtol=0.0, atol=0.01,
         reference=lambda p: axle_distances(p)[1], hint="$b = L - f$."),
    Task("front_cornering_stiffness", "$C_{12}$: front axle cornering stiffness, from steady cornering at the teacher's "
         "speed and steering-wheel angle (see the parameters).", unit="N/rad", rtol=0.05,
         reference=lambda p: cornering_stiffnesses(p)[0],
         hint="$F_{y,f} = m a_y b/L$; $\\alpha_f = \\delta_H/i_s - \\beta - f r/v$."),
    Task("rear_cornering_stiffness", "$C_{34}$: rear axle cornering stiffness, from the same steady cornering.", unit="N/rad",
         rtol=0.05, reference=lambda p: cornering_stiffnesses(p)[1],
         hint="$F_{y,r} = m a_y f/L$; $\\alpha_r = -\\beta + b r/v$."),
    Task("steering_ratio", "$i_s$: the effective steering ratio, from sinusoidal steering on a road with friction 0.01.",
         unit="-", rtol=0.015, reference=effective_steering_ratio,
         hint="Amplitude of the steering-wheel angle over the amplitude of the mean front road-wheel angle."),
    Task("unsprung_yaw_inertia", "The unsprung parts' extra yaw moment of inertia about the car's centre of gravity "
         "(point masses at the wheel centres).", unit="kg m^2", rtol=0.03, reference=unsprung_yaw_inertia,
         hint="$\\sum m_u (x^2 + y^2)$ over the four wheels, $x = f$ or $b$, $y$ = half the track."),
    Task("bicycle_yaw_rate_gain", "The bicycle's steady-state yaw-rate gain $r/\\delta_H$ at the teacher's speed, with "
         "your parameters.", unit=YAW_GAIN_UNIT, rtol=0.03, reference=lambda p: reference_bicycle(p).yaw_rate_gain(p.task_speed),
         hint="$v/(L (1 + K v^2))/i_s$ with $K = m (b C_{34} - f C_{12})/(C_{12} C_{34} L^2)$."),
    Task("phase_parting_frequency", "The lowest frequency where the yaw-rate phases of the bicycle and the linearised "
         "complex model differ by 10 degrees, at the teacher's speed.", unit="rad/s", rtol=0.15,
         reference=reference_phase_parting, hint="The bicycle-against-complex-model experiment reports it per speed."),
] + [
    Task(f"loop_damping_{str(tp).replace('.', '_')}", f"The damping ratio of the driver-vehicle loop's dominant "
         f"closed-loop pole at "
         f"preview time {tp} s, at the teacher's speed, with the driver assuming your steering ratio and the "
         "teacher's driver lag.", unit="-", rtol=0.0, atol=0.02, reference=reference_loop_damping(tp),
         hint="The driver-vehicle loop experiment gives the damping per preview time (negative: unstable).")
    for tp in TASK_PREVIEW_TIMES
]


# --------------------------------------------------------------------------------------------
# The lab
# --------------------------------------------------------------------------------------------

_BODE_YAW = [Plot(id="yaw_magnitude", title="Yaw rate / steering-wheel angle: magnitude", dataset="bode",
                  y=["yaw_rate_magnitude"], log_x=True),
             Plot(id="yaw_phase", title="Yaw rate / steering-wheel angle: phase (unwrapped)", dataset="bode",
                  y=["yaw_rate_phase"], log_x=True)]
_BODE_AY = [Plot(id="ay_magnitude", title="Lateral acceleration / steering-wheel angle: magnitude", dataset="bode",
                 y=["lateral_acceleration_magnitude"], log_x=True),
            Plot(id="ay_phase", title="Lateral acceleration / steering-wheel angle: phase (unwrapped)", dataset="bode",
                 y=["lateral_acceleration_phase"], log_x=True)]
_POLES = Plot(id="poles", title="Pole map", dataset="poles", y=["imaginary_part"], mode="markers")

LAB = Lab(
    id="handling-linear",
    title="Handling: linearisation, bicycle model and a preview driver",
    summary="Linearise a 31-state car about straight running, find the parameters of a bicycle model by virtual "
            "experiments, compare both in Bode diagrams over speed, and close a preview-driver loop around the car.",
    # 4: steady cornering's angles in rad, step steer records the heave (outputs only: cached runs are not
    #    served again; the reference answers do not move, a stale set recomputes the same numbers);
    # 3: model variants and every bicycle speed's state space kept (cached runs are not served again);
    # 2: load-dependent MF 5.2 lateral relaxation lengths (answers moved ~1e-3..1e-2)
    version="4",
    warm_up="step-steer",  # loads the compiled car (models/vehicles/handling_kernel.py)
    parameters=HandlingParameters,
    experiments=[  # in the course's order: linearise (5.1), then the virtual experiments (5.2), ...
        Experiment(id="linearise", title="Linearise",
                   description="Trim straight ahead at a speed, linearise (central differences with step control), "
                               "eigenvalues, Bode diagrams of yaw rate and lateral acceleration, dslin.mat.",
                   inputs=LineariseInputs, run=run_linearise, output_points=linearise_points, output_inputs=("points",),
                   metrics=[MetricSpec("trim_residual", "-"), MetricSpec("yaw_rate_gain", YAW_GAIN_UNIT),
                            MetricSpec("lateral_acceleration_gain", "m/s^2/rad")],
                   plots=_BODE_YAW + _BODE_AY + [_POLES]),
        Experiment(id="straight-ahead", title="Straight ahead",
                   description="Steady straight running: the four tyre normal forces (wheel scales on the move).",
                   inputs=StraightInputs, run=run_straight, output_points=no_output_points,
                   metrics=[MetricSpec(f"normal_force_{w}", "N") for w in WHEELS] + [MetricSpec("trim_residual", "-")]),
        Experiment(id="steady-cornering", title="Steady cornering",
                   description="The steady state at a constant small steering-wheel angle: per-tyre lateral forces, "
                               "body slip angle, yaw rate, lateral acceleration (angles in rad, as the bicycle "
                               "formulas take them).",
                   inputs=CorneringInputs, run=run_cornering, output_points=no_output_points,
                   metrics=[MetricSpec(f"lateral_force_{w}", "N") for w in WHEELS]
                   + [MetricSpec("body_slip_angle", CORNERING_ANGLE_UNIT), MetricSpec("yaw_rate", "rad/s"),
                      MetricSpec("lateral_acceleration", "m/s^2")]),
        Experiment(id="sine-steer", title="Sinusoidal steering on ice",
                   description="A sinusoidal steering-wheel angle on a road with almost no friction: road-wheel angles "
                               "against the steering-wheel angle, free of tyre forces.",
                   inputs=SineSteerInputs, run=run_sine_steer, output_points=sine_steer_points,
                   signals=[SignalSpec("steering_wheel_angle", "deg"), SignalSpec("road_wheel_angle_fl", "deg"),
                            SignalSpec("road_wheel_angle_fr", "deg")],
                   metrics=[MetricSpec("steering_wheel_amplitude", "deg"), MetricSpec("road_wheel_amplitude", "deg")],
                   plots=[Plot(id="angles", title="Steering-wheel and road-wheel angles", dataset="time",
                               y=["road_wheel_angle_fl", "road_wheel_angle_fr", "road_wheel_angle_mean"],
                               y2=["steering_wheel_angle"]),
                          Plot(id="angle_map", title="Road-wheel against steering-wheel angle", dataset="time",
                               x="steering_wheel_angle", y=["road_wheel_angle_fl", "road_wheel_angle_fr"])],
                   duration=lambda i: float(i.duration)),
        Experiment(id="step-steer", title="Step steer",
                   description="The nonlinear time response to a (ramped) step of the steering-wheel angle.",
                   inputs=StepSteerInputs, run=run_step_steer, output_points=step_steer_points,
                   signals=[SignalSpec("yaw_rate", "rad/s"), SignalSpec("lateral_acceleration", "m/s^2"),
                            SignalSpec("roll_angle", "deg"), SignalSpec("body_slip_angle", "deg")],
                   metrics=[MetricSpec("final_yaw_rate", "rad/s"), MetricSpec("yaw_rate_overshoot", "%"),
                            MetricSpec("response_time", "s")],
                   plots=[Plot(id="yaw", title="Yaw rate and lateral acceleration", dataset="time", y=["yaw_rate"],
                               y2=["lateral_acceleration"]),
                          Plot(id="angles", title="Body slip and roll", dataset="time",
                               y=["body_slip_angle", "roll_angle"]),
                          Plot(id="steer", title="Road-wheel angles", dataset="time",
                               y=["road_wheel_angle_fl", "road_wheel_angle_fr", "road_wheel_angle_rl", "road_wheel_angle_rr"]),
                          Plot(id="loads", title="Tyre normal forces", dataset="time",
                               y=[f"normal_force_{w}" for w in WHEELS]),
                          Plot(id="path", title="Path", dataset="time", x="x", y=["y"], labels={"y": "car's path"})],
                   animation=Animation(kind="vehicle-roll", dataset="time",
                                       signals={"x": "x", "y": "y", "yaw": "heading", "roll": "roll_angle",
                                                "steer_fl": "road_wheel_angle_fl", "steer_fr": "road_wheel_angle_fr",
                                                "load_fl": "normal_force_fl", "load_fr": "normal_force_fr",
                                                "load_rl": "normal_force_rl", "load_rr": "normal_force_rr",
                                                "speed": "speed", "lateral_acceleration": "lateral_acceleration",
                                                "pitch": "pitch_angle", "heave": "heave"},
                                       options={"wheelbase": 2.55, "track": 1.48, "cg_height": 0.55,
                                                "angle_unit": "deg"}),
                   duration=lambda i: float(i.duration)),
        Experiment(id="bicycle", title="Bicycle model against the complex model",
                   description="Your bicycle parameters give its state space; its Bode diagram is overlaid on the "
                               "linearised complex model at the same speeds.",
                   inputs=BicycleInputs, run=run_bicycle, output_points=bicycle_points, output_inputs=("points", "speeds"),
                   metrics=[MetricSpec("stability_factor", "s^2/m^2"), MetricSpec("characteristic_speed", "m/s")],
                   plots=_BODE_YAW + _BODE_AY + [_POLES]),
        Experiment(id="driver-loop", title="Driver-vehicle loop with preview",
                   description="A preview driver closes the loop around the linearised car: from the preview point's "
                               "lateral position to the car's, for several preview times.",
                   inputs=DriverLoopInputs, run=run_driver_loop, output_points=driver_loop_points, output_inputs=("points", "preview_times"),
                   plots=[Plot(id="loop_magnitude", title="Car / preview-point lateral position: magnitude",
                               dataset="bode", y=["magnitude"], log_x=True),
                          Plot(id="loop_phase", title="Car / preview-point lateral position: phase (unwrapped)",
                               dataset="bode", y=["phase"], log_x=True),
                          Plot(id="loop_poles", title="Closed-loop pole map", dataset="poles", y=["imaginary_part"],
                               mode="markers")]),
    ],
    tasks=TASKS,
    text_file=TEXTS_DIR / "handling-linear.md",
    diagram=[
        {"id": "driver", "kind": "source", "label": "steering wheel / preview driver"},
        {"id": "steering", "kind": "spring", "label": "steering compliance, Ackermann"},
        {"id": "tyres", "kind": "tyre", "label": "Magic Formula tyres with relaxation"},
        {"id": "suspension", "kind": "spring", "label": "springs, dampers, anti-roll bars, toe and camber"},
        {"id": "body", "kind": "vehicle", "label": "sprung body: roll, pitch, heave, yaw"},
        {"id": "linear", "kind": "sensor", "label": "trim and linearisation, exported as dslin.mat"},
    ],
)
