"""Lab "awd-coupling": a torque-on-demand four-wheel-drive car over an 18-minute urban cycle with a
split-friction corner (KTH course, exercise 3, paper section 4).

Physics lives in ``models`` (:mod:`models.vehicles.awd_car`, :mod:`models.driveline`,
:mod:`models.magic_formula`, :mod:`models.drivers`, :mod:`models.cycles`); this module declares the
parameters, experiments and tasks and turns model output into a Result.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace
from collections import OrderedDict
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from labs.base import (TEXTS_DIR, Animation, Dataset, Experiment, ExperimentInputs, Lab, LabError, Metric,
                       MetricSpec, ParameterSet, Plot, ProgressFn, Result, Series, SignalSpec, Task, no_progress,
                       param)
from models.cycles import (BUILTIN_CYCLES, JUNCTION_RADII, Cycle, Reference, Route, builtin_cycle, corners_for_cycle,
                           split_mu_patch, validate_cycle)
from models.driveline import COUPLING_MODES, Coupling, Driveline, Engine, Gearbox, OpenDifferential
from models.driveline import coupling_capacity, coupling_element
from models.vehicles.awd_car import (ENERGY_NAMES, I_CAP, I_E, I_S, I_TW, I_W, LOSS_NAMES, WHEELS, AwdCar, AwdSimulation,
                                     SimulationResult, energy_balance)

CouplingMode = Literal["off", "on-demand", "locked", "active"]
CycleName = Literal["urban-1080", "ece15x4", "custom"]
CYCLE_OUTPUT_STEP = 0.1  # s, output interval over a whole cycle (10 801 samples for 1080 s)
CORNER_OUTPUT_STEP = 0.02  # s, output interval of the split-friction corner
COUPLING_MAP_SAMPLES = 401  # slip speeds of the coupling map
MAX_CUSTOM_POINTS = 4000
# A custom cycle's time steps [s]: finer than 1 ms is no driving cycle (and 1e-300 s steps broke the
# route's interpolation in the worker); coarser than 100 s is more likely ms read as s than a cycle.
MIN_CUSTOM_STEP, MAX_CUSTOM_STEP = 1e-3, 100.0
MAX_CYCLE_DURATION = 1200.0  # s, this lab's own limit of simulated time (above the server default)
RTOL = 1e-4

# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


class AwdParameters(ParameterSet):
    mass: float = param(1600.0, unit="kg", symbol="m", gt=800, le=3500, gen=(1450, 1750, 10),
                        description="vehicle mass")
    yaw_inertia: float = param(2600.0, unit="kg*m^2", symbol="I_z", gt=500, le=8000, gen=(2300, 2900, 50),
                               description="yaw moment of inertia")
    wheelbase: float = param(2.65, unit="m", symbol="L", gt=2.0, le=3.5, gen=(2.55, 2.75, 0.01),
                             description="wheelbase")
    cg_to_front: float = param(1.10, unit="m", symbol="a", gt=0.5, le=2.0, gen=(1.00, 1.20, 0.01),
                               description="centre of gravity to front axle")
    cg_height: float = param(0.55, unit="m", symbol="h", gt=0.3, le=1.0, gen=(0.50, 0.60, 0.01),
                             description="centre of gravity height")
    track: float = param(1.55, unit="m", symbol="t", gt=1.2, le=1.9, gen=(1.52, 1.60, 0.01),
                         description="track width (front and rear)")
    wheel_radius: float = param(0.30, unit="m", symbol="R_e", gt=0.25, le=0.40, gen=(0.29, 0.31, 0.005),
                                description="effective rolling radius")
    drag_area: float = param(0.70, unit="m^2", symbol="c_d A", gt=0.3, le=1.5, gen=(0.62, 0.76, 0.01),
                             description="drag coefficient times frontal area")
    tyre_mu_scale: float = param(1.0, unit="-", symbol="\\lambda_\\mu", gt=0.2, le=1.3, gen=(0.95, 1.05, 0.01),
                                 description="friction scale of the tyres on the dry road (Magic Formula lambda_mu)")
    gearbox_efficiency: float = param(0.96, unit="-", symbol="\\eta_g", gt=0.8, le=1.0, gen=(0.95, 0.97, 0.005),
                                      description="gearbox efficiency")
    final_drive_ratio: float = param(3.94, unit="-", symbol="i_f", gt=2.0, le=6.0, gen=(3.7, 4.2, 0.02),
                                     description="front final drive (front differential) ratio")
    front_diff_efficiency: float = param(0.97, unit="-", symbol="\\eta_f", gt=0.8, le=1.0, gen=(0.96, 0.98, 0.005),
                                         description="front differential efficiency")
    rear_diff_ratio: float = param(2.6, unit="-", symbol="i_r", gt=1.5, le=5.0, gen=(2.4, 2.8, 0.02),
                                   description="rear differential ratio (also the power take-off ratio)")
    rear_diff_efficiency: float = param(0.96, unit="-", symbol="\\eta_r", gt=0.8, le=1.0, gen=(0.94, 0.97, 0.005),
                                        description="rear drive efficiency (power take-off and rear differential)")
    coupling_capacity: float = param(1200.0, unit="N*m", symbol="T_{max}", gt=100, le=3000, gen=(1000, 1500, 50),
                                     description="coupling torque capacity (plates fully clamped)")
    # the on-demand defaults (lab text, "The coupling"): an electronically controlled, pre-pressurised coupling
    # (Haldex generation 4 type): no preload, no torque below a slip band of 0.5 rad/s, then 100 N*m per rad/s
    coupling_preload: float = param(0.0, unit="N*m", symbol="T_{pre}", ge=0, le=300, gen=(0, 10, 1),
                                    description="coupling preload (plate spring)")
    coupling_gain: float = param(100.0, unit="N*m*(s/rad)^n", symbol="k_\\omega", ge=0, le=1000, gen=(80, 120, 5),
                                 description="coupling gain: torque per (slip speed beyond the slip band)^n")
    coupling_exponent: float = param(1.0, unit="-", symbol="n", ge=1.0, le=3.0,
                                     description="coupling law exponent n (1: valve-controlled clamp; 2: a speed-sensing "
                                                 "pump through a throttle, pressure ~ flow^2)")
    coupling_threshold: float = param(0.5, unit="rad/s", symbol="\\Delta\\omega_0", ge=0, le=20,
                                      description="coupling slip band: the slip speed the law lets pass before it "
                                                  "clamps (an ECU's threshold; 0 for a purely speed-sensing pump)")
    coupling_lag: float = param(0.08, unit="s", symbol="\\tau_p", gt=0.005, le=1.0, gen=(0.05, 0.15, 0.01),
                                description="coupling pressure build-up time constant")
    split_mu_low: float = param(0.15, unit="-", symbol="\\mu_{low}", gt=0.05, le=1.0, gen=(0.10, 0.20, 0.01),
                                description="friction scale on the low side of the split-friction patch")
    split_mu_high: float = param(1.0, unit="-", symbol="\\mu_{high}", gt=0.2, le=1.3, gen=(0.9, 1.0, 0.01),
                                 description="friction scale on the high side of the split-friction patch")
    split_low_side: Literal["left", "right"] = Field(
        "left", description="which side of the patch is slippery", json_schema_extra={"unit": "-", "teacher_set": True,
                                                                                      "hidden": False})

    @model_validator(mode="after")
    def _consistent(self):
        if not self.cg_to_front < self.wheelbase - 0.3:
            raise ValueError(f"cg_to_front must be at least 0.3 m less than the wheelbase ({self.wheelbase} m)")
        if not self.split_mu_low < self.split_mu_high:
            raise ValueError("split_mu_low must be below split_mu_high")
        return self


def build_car(p: AwdParameters, mode: str) -> AwdCar:
    driveline = Driveline(
        engine=Engine(),
        gearbox=Gearbox(efficiency=p.gearbox_efficiency),
        front=OpenDifferential(p.final_drive_ratio, p.front_diff_efficiency),
        rear=OpenDifferential(p.rear_diff_ratio, p.rear_diff_efficiency),
        coupling=Coupling(mode, capacity=p.coupling_capacity, preload=p.coupling_preload, gain=p.coupling_gain,
                          lag=p.coupling_lag, exponent=p.coupling_exponent,
                          threshold=p.coupling_threshold),
    )
    return AwdCar(mass=p.mass, yaw_inertia=p.yaw_inertia, cg_to_front=p.cg_to_front,
                  cg_to_rear=p.wheelbase - p.cg_to_front, track_front=p.track, track_rear=p.track,
                  cg_height=p.cg_height, wheel_radius=p.wheel_radius, drag_area=p.drag_area,
                  mu_scale=p.tyre_mu_scale, driveline=driveline)


# --------------------------------------------------------------------------------------------
# Inputs
# --------------------------------------------------------------------------------------------


class CouplingMapInputs(ExperimentInputs):
    coupling_mode: CouplingMode = Field("on-demand", description="coupling mode")
    max_slip_speed: float = param(30.0, unit="rad/s", gt=0, le=500, description="largest front-rear propshaft slip speed shown")


class CycleInputs(ExperimentInputs):
    coupling_mode: CouplingMode = Field("on-demand", description="coupling mode: off (front-wheel drive), on-demand, locked, "
                                                                  "active (on demand plus a pre-load on throttle and yaw-rate error)")
    cycle: CycleName = Field("urban-1080", description="driving cycle: urban-1080 (UDDS 1052 s + idle, 18 min), "
                                                       "ece15x4 (NEDC urban part, 780 s) or custom")
    custom_time: list[float] | None = Field(None, max_length=MAX_CUSTOM_POINTS,
                                            description=f"custom cycle: times [s], strictly increasing (at most {MAX_CUSTOM_POINTS})")
    custom_speed: list[float] | None = Field(None, max_length=MAX_CUSTOM_POINTS,
                                             description="custom cycle: speeds [m/s] >= 0, one per time")

    @field_validator("custom_time")
    @classmethod
    def _times(cls, t: list[float] | None) -> list[float] | None:
        if t is None:
            return t
        if len(t) < 2:
            raise ValueError("a cycle needs at least 2 points")
        k = next((k for k, x in enumerate(t) if not math.isfinite(x)), None)
        if k is not None:
            raise ValueError(f"times must be finite numbers (custom_time[{k}] = {t[k]})")
        k = next((k for k in range(1, len(t)) if not t[k] > t[k - 1]), None)
        if k is not None:
            raise ValueError(f"time must increase strictly (custom_time[{k}] = {t[k]:g} <= custom_time[{k - 1}] = {t[k - 1]:g})")
        k = next((k for k in range(1, len(t)) if not MIN_CUSTOM_STEP <= t[k] - t[k - 1] <= MAX_CUSTOM_STEP), None)
        if k is not None:
            raise ValueError(f"time steps must be {MIN_CUSTOM_STEP:g} s to {MAX_CUSTOM_STEP:g} s (custom_time[{k}] - "
                             f"custom_time[{k - 1}] = {t[k] - t[k - 1]:g} s)")
        if t[-1] - t[0] > MAX_CYCLE_DURATION:
            raise ValueError(f"a custom cycle may last at most {MAX_CYCLE_DURATION:g} s (got {t[-1] - t[0]:g} s)")
        return t

    @field_validator("custom_speed")
    @classmethod
    def _speeds(cls, v: list[float] | None, info) -> list[float] | None:
        if v is None:
            return v
        t = info.data.get("custom_time")
        if t is not None and len(t) != len(v):
            raise ValueError(f"needs one speed per time: {len(v)} speeds for {len(t)} times (same length)")
        validate_cycle(t if t is not None and len(t) == len(v) else list(range(len(v))), v,
                       max_points=MAX_CUSTOM_POINTS)
        return v

    @model_validator(mode="after")
    def _custom(self):
        if self.cycle == "custom":
            if self.custom_time is None or self.custom_speed is None:
                raise ValueError("cycle 'custom' needs custom_time and custom_speed")
        elif self.custom_time is not None or self.custom_speed is not None:
            raise ValueError("custom_time and custom_speed are only used with cycle 'custom'")
        return self


class CornerInputs(ExperimentInputs):
    coupling_mode: CouplingMode = Field("on-demand", description="coupling mode")
    cycle: Literal["urban-1080", "ece15x4"] = Field("urban-1080", description="the cycle whose split-friction corner is driven")


# --------------------------------------------------------------------------------------------
# Cycle, route, simulation
# --------------------------------------------------------------------------------------------


def make_cycle(i: CycleInputs | CornerInputs) -> Cycle:
    if i.cycle == "custom":
        t, v = validate_cycle(i.custom_time, i.custom_speed, max_points=MAX_CUSTOM_POINTS)
        return Cycle("custom", t, v, "custom cycle from the experiment inputs")
    return builtin_cycle(i.cycle)


def make_route(cycle: Cycle, p: AwdParameters) -> tuple[Reference, Route, int | None]:
    ref = Reference.from_cycle(cycle)
    corners = corners_for_cycle(ref)
    if not corners:
        return ref, Route.build([], ref.s[-1] + 200.0), None
    k, patch = split_mu_patch(ref, corners, p.split_mu_low, p.split_mu_high, p.split_low_side)
    return ref, Route.build(corners, ref.s[-1] + 200.0, patch=patch), k


def _key(p: AwdParameters) -> str:
    return p.model_dump_json()


_CACHE: OrderedDict[tuple, tuple] = OrderedDict()
_CACHE_SIZE = 6  # a student's three cycle runs and three corners (the tasks reuse the runs' results)


def _simulate(p: AwdParameters, mode: str, cycle: Cycle, window: str, progress: ProgressFn,
              start: np.ndarray | None = None):
    """One run: the whole cycle, or the split-friction corner from the cycle's own state at the
    window's start (``start``, or integrated here from t = 0 without outputs). Both take the states
    every PEAK_STEP over the corner window as well, for the graded extrema."""
    ref, route, corner = make_route(cycle, p)
    car = build_car(p, mode)
    sim = AwdSimulation(car, ref, route)
    window_t = None if route.patch is None else corner_window(ref, route, sim.shift_times())
    fine = None if window_t is None else peak_times(*window_t)
    try:
        if window == "cycle":
            res = sim.run(0.0, cycle.duration, CYCLE_OUTPUT_STEP, rtol=RTOL, extra_times=fine, progress=progress)
        else:
            if window_t is None:
                raise LabError("this cycle has no corner for the split-friction patch")
            t0, t1 = window_t
            if start is None:  # the cycle up to the window (no outputs): its state there, exactly
                start = sim.run(0.0, t0, None, rtol=RTOL, progress=lambda f: progress(0.9 * f)).segment_state(t0)
            res = sim.run(t0, t1, CORNER_OUTPUT_STEP, rtol=RTOL, x0=start, extra_times=fine, progress=progress)
    except RuntimeError as err:
        raise LabError(f"the car could not be simulated: {err}") from err
    return car, ref, route, res


PEAK_STEP = 0.002  # s: the solver's dense output is read this often over the corner window for the extrema
CORNER_MAX_DURATION = 60.0  # s


def peak_times(t0: float, t1: float) -> np.ndarray:
    """The times (multiples of PEAK_STEP, the same in every run) at which the graded extrema are read."""
    k0, k1 = math.ceil(t0 / PEAK_STEP - 1e-6), math.floor(t1 / PEAK_STEP + 1e-6)
    return np.round(np.arange(k0, k1 + 1) * PEAK_STEP, 9)


def corner_window(ref: Reference, route: Route, shifts: np.ndarray) -> tuple[float, float]:
    """The split-friction corner alone: it starts at the last gear shift before 8 s ahead of the
    corner (or, when the cycle stops on the patch, before 4 s ahead of pulling away). The solver
    restarts at every shift, so a run that starts there from the cycle's state integrates exactly as
    the cycle run does. It ends 12 s after the patch (20..60 s in all)."""
    patch = route.patch
    corner = next(c for c in route.corners if c.s_start <= patch.s_start <= c.s_end)
    t_in = ref.time_at_distance(corner.s_start)
    t0 = max(0.0, t_in - 8.0)
    on_patch = (ref.s >= patch.s_start) & (ref.s <= patch.s_end)
    standing = on_patch & (ref.v <= 1e-3)
    if standing.any():
        k = int(np.flatnonzero(standing)[-1])  # the last standstill sample on the patch: it pulls away next
        t0 = max(t0, float(ref.t[k]) - 4.0)
    before = shifts[shifts <= t0 + 1e-9]
    t0 = float(before[-1]) if before.size else 0.0
    t_out = float(ref.t[min(int(np.searchsorted(ref.s, patch.s_end)), ref.t.size - 1)])
    t1 = min(float(ref.t[-1]), max(t0 + 20.0, min(t0 + CORNER_MAX_DURATION, t_out + 12.0)))
    return t0, round(t1, 2)


def shift_times(p: AwdParameters, ref: Reference) -> np.ndarray:
    """The car's gear-shift times on this reference (without building a simulation)."""
    g = build_car(p, "off").driveline.gearbox.schedule(ref.v)
    return ref.t[np.flatnonzero(np.diff(g)) + 1]


def simulate(p: AwdParameters, mode: str, cycle: Cycle, window: str, progress: ProgressFn = no_progress):
    """One simulation; built-in cycles are kept (a few, in this process) so the reference answers of
    the tasks reuse the runs a student just made instead of simulating the cycle again, and a corner
    starts from a kept cycle run's state instead of integrating the cycle up to it."""
    if cycle.name not in BUILTIN_CYCLES:
        return _simulate(p, mode, cycle, window, progress)
    key = (_key(p), mode, cycle.name, window)
    if key in _CACHE:
        _CACHE.move_to_end(key)
        progress(1.0)
        return _CACHE[key]
    start = None
    whole = _CACHE.get((_key(p), mode, cycle.name, "cycle"))
    if window == "corner" and whole is not None and whole[2].patch is not None:
        t0 = corner_window(whole[1], whole[2], shift_times(p, whole[1]))[0]
        start = whole[3].segment_state(t0)
    out = _simulate(p, mode, cycle, window, progress, start)
    _CACHE[key] = out
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return out


# --------------------------------------------------------------------------------------------
# Result
# --------------------------------------------------------------------------------------------

KMH = 3.6

SIGNALS = [
    SignalSpec("speed", "km/h", "speed"), SignalSpec("speed_ref", "km/h", "reference speed"),
    SignalSpec("steering_wheel_angle", "deg", "steering-wheel angle"),
    SignalSpec("prop_front_speed", "rad/s", "coupling input speed (front propshaft)"),
    SignalSpec("prop_rear_speed", "rad/s", "coupling output speed (rear propshaft)"),
    SignalSpec("prop_speed_difference", "rad/s", "coupling slip speed (front - rear)"),
    SignalSpec("coupling_torque", "N*m", "coupling torque"),
    SignalSpec("coupling_capacity", "N*m", "coupling torque capacity"),
    *[SignalSpec(f"w_{w}", "rad/s", f"wheel speed {w.upper()}") for w in WHEELS],
    *[SignalSpec(f"drive_torque_{w}", "N*m", f"drive torque {w.upper()}") for w in WHEELS],
    *[SignalSpec(f"slip_{w}", "-", f"longitudinal slip {w.upper()}") for w in WHEELS],
    *[SignalSpec(f"mu_{w}", "-", f"road friction scale under {w.upper()}") for w in WHEELS],
    SignalSpec("front_torque_share", "-", "front share of the drive torque"),
    SignalSpec("left_torque_share_front", "-", "left share of the front drive torque"),
    SignalSpec("yaw_rate", "deg/s", "yaw rate"), SignalSpec("body_slip_angle", "deg", "body slip angle"),
    SignalSpec("lateral_deviation", "m", "lateral deviation from the route (left +)"),
    SignalSpec("x", "m", "x position"), SignalSpec("y", "m", "y position"), SignalSpec("heading", "rad", "heading"),
    SignalSpec("route_x", "m", "route x at the car's station"), SignalSpec("route_y", "m", "route y at the car's station"),
    SignalSpec("gear", "-", "gear"), SignalSpec("engine_speed", "rad/s", "engine speed"),
    SignalSpec("engine_torque", "N*m", "engine torque"),
    *[SignalSpec(f"P_{n}", "kW", f"power: {n.replace('_', ' ')}") for n in ENERGY_NAMES],
    *[SignalSpec(f"E_{n}", "kJ", f"energy: {n.replace('_', ' ')}") for n in ENERGY_NAMES],
]


def _series(name: str, values, unit: str, label: str = "") -> Series:
    return Series(name, unit, np.asarray(values, dtype=float), label)


def _route_step(route: Route) -> int:
    """Every how many route samples the route dataset keeps one: about one per metre."""
    return max(1, int(round(1.0 / route.ds)))


def _result(car: AwdCar, ref: Reference, route: Route, res: SimulationResult, window: str) -> Result:
    o, t = res.outputs, res.t
    st = res.state
    drive = np.stack([o[f"drive_torque_{w}"] for w in WHEELS])
    total = drive.sum(axis=0)
    safe = np.where(np.abs(total) > 1.0, total, np.nan)
    front_share = (drive[0] + drive[1]) / safe
    front_total = drive[0] + drive[1]
    left_share = drive[0] / np.where(np.abs(front_total) > 1.0, front_total, np.nan)
    xr, yr, _, _ = route.lookup(st("station"))
    series = [
        _series("speed", st("vx") * KMH, "km/h", "speed"),
        _series("speed_ref", o["v_ref"] * KMH, "km/h", "reference speed"),
        _series("steering_wheel_angle", np.degrees(o["steering_wheel_angle"]), "deg", "steering-wheel angle"),
        _series("prop_front_speed", o["prop_front_speed"], "rad/s", "coupling input (front propshaft)"),
        _series("prop_rear_speed", o["prop_rear_speed"], "rad/s", "coupling output (rear propshaft)"),
        _series("prop_speed_difference", o["prop_speed_difference"], "rad/s", "coupling slip speed"),
        _series("coupling_torque", o["coupling_torque"], "N*m", "coupling torque"),
        _series("coupling_capacity", o["coupling_capacity"], "N*m", "coupling capacity"),
    ]
    series += [_series(f"w_{w}", st(f"w_{w}"), "rad/s", f"wheel speed {w.upper()}") for w in WHEELS]
    series += [_series(f"drive_torque_{w}", o[f"drive_torque_{w}"], "N*m", f"drive torque {w.upper()}") for w in WHEELS]
    series += [_series(f"slip_{w}", o[f"slip_{w}"], "-", f"slip {w.upper()}") for w in WHEELS]
    series += [_series(f"mu_{w}", o[f"mu_{w}"], "-", f"friction under {w.upper()}") for w in WHEELS]
    series += [
        _series("front_torque_share", front_share, "-", "front share of drive torque"),
        _series("left_torque_share_front", left_share, "-", "left share of front drive torque"),
        _series("yaw_rate", np.degrees(st("yaw_rate")), "deg/s", "yaw rate"),
        _series("body_slip_angle", np.degrees(o["body_slip_angle"]), "deg", "body slip angle"),
        _series("lateral_deviation", o["lateral_error"], "m", "lateral deviation"),
        _series("x", st("x"), "m", "x"), _series("y", st("y"), "m", "y"), _series("heading", st("heading"), "rad", "heading"),
        _series("route_x", xr, "m", "route x"), _series("route_y", yr, "m", "route y"),
        _series("gear", res.gear, "-", "gear"), _series("engine_speed", o["engine_speed"], "rad/s", "engine speed"),
        _series("engine_torque", o["engine_torque"], "N*m", "engine torque"),
    ]
    series += [_series(f"P_{n}", o[f"P_{n}"] / 1e3, "kW", f"power: {n.replace('_', ' ')}") for n in ENERGY_NAMES]
    series += [_series(f"E_{n}", (res.energy(n) - res.energy(n)[0]) / 1e3, "kJ", f"energy: {n.replace('_', ' ')}")
               for n in ENERGY_NAMES]
    series = [s for s in series if s.name in {x.name for x in SIGNALS}]
    datasets = [Dataset("time", Series("time", "s", t, "time"), series)]
    # the route and the patch as their own dataset over arc length (the x-y plot and the animation)
    step = _route_step(route)
    s_grid = route.s[::step]
    datasets.append(Dataset("route", Series("station", "m", s_grid, "route station"), [
        _series("route_x", route.x[::step], "m", "route x"), _series("route_y", route.y[::step], "m", "route y"),
        _series("curvature", route.curvature[::step], "1/m", "route curvature")]))
    messages = []
    patch = route.patch
    if patch is not None:
        xs, ys, hs, _ = route.lookup(np.array([patch.s_start, patch.s_end]))
        datasets.append(Dataset("patch", Series("station", "m", np.array([patch.s_start, patch.s_end]), "patch ends"), [
            _series("patch_x", xs, "m", "patch x"), _series("patch_y", ys, "m", "patch y"),
            _series("patch_heading", hs, "rad", "patch heading"),
            _series("mu_left", [patch.mu_left] * 2, "-", "friction left"),
            _series("mu_right", [patch.mu_right] * 2, "-", "friction right")]))
    else:
        messages.append("this cycle has no slow stretch long enough for a corner: no route corners, no patch")
    metrics = _metrics(car, ref, route, res, window)
    if window == "cycle":
        messages.append(_breakdown_message(metrics))
    return Result(metrics=metrics, datasets=datasets, messages=messages)


def _metrics(car: AwdCar, ref: Reference, route: Route, res: SimulationResult, window: str) -> dict[str, Metric]:
    o, t = res.outputs, res.t
    m: dict[str, Metric] = {}
    eb = energy_balance(car, res)
    m["engine_work"] = Metric(eb["engine_work"] / 1e3, "kJ", "engine work")
    for n in LOSS_NAMES:
        m[f"loss_{n}"] = Metric(eb["losses"][n] / 1e3, "kJ", f"loss: {n.replace('_', ' ')}")
    driveline = sum(eb["losses"][n] for n in ("launch_clutch", "gearbox", "front_diff", "coupling", "rear_diff"))
    m["driveline_loss"] = Metric(driveline / 1e3, "kJ", "driveline losses (clutch, gearbox, differentials, coupling)")
    m["driveline_loss_share"] = Metric(driveline / eb["engine_work"] if eb["engine_work"] > 0 else None, "-",
                                       "driveline losses / engine work")
    m["kinetic_energy_change"] = Metric(eb["kinetic_change"] / 1e3, "kJ", "change of kinetic energy")
    m["energy_balance_error"] = Metric(eb["relative_error"], "-", "energy balance error",
                                       note="|engine work - kinetic energy change - losses| / (engine work + initial kinetic energy)")
    v_err = (res.state("vx") - o["v_ref"]) * KMH
    m["speed_rms_error"] = Metric(float(np.sqrt(np.mean(v_err**2))), "km/h", "speed tracking error (RMS)")
    m["max_lateral_deviation"] = Metric(float(np.abs(o["lateral_error"]).max()), "m", "largest lateral deviation from the route")
    if window == "cycle":
        m["stops"] = Metric(float(ref.stops()), "-", "stops of the cycle (standstills after moving)")
        m.update(_junction_metrics(route, res))
    patch = route.patch
    if patch is None:
        for name, unit, label in SPLIT_METRICS:
            m[name] = Metric(None, unit, label, note="no split-friction patch on this cycle")
        return m
    m.update(_split_metrics(car, ref, patch, res))
    if window == "cycle":
        m.update(_outside_split_metrics(ref, route, res))
    s = res.state("station")
    t_patch = ref.time_at_distance(patch.s_start)
    if t[0] <= t_patch <= t[-1]:
        m["patch_arrival_error"] = Metric(float(abs(np.interp(t_patch, t, s) - patch.s_start)), "m",
                                          "distance error when the cycle reaches the patch")
    else:
        m["patch_arrival_error"] = Metric(None, "m", "distance error when the cycle reaches the patch",
                                          note=(f"the cycle reaches the patch at {t_patch:.1f} s, before this run "
                                                f"starts ({t[0]:.1f} s)") if t_patch < t[0] else
                                          (f"the cycle reaches the patch at {t_patch:.1f} s, after this run ends "
                                           f"({t[-1]:.1f} s)"))
    return m


JUNCTION_RADIUS = max(JUNCTION_RADII)  # m: corners up to this radius are junction turns
JUNCTION_LOSSES = ("rear_diff", "coupling", "tyre_longitudinal", "tyre_lateral")


def _junction_metrics(route: Route, res: SimulationResult) -> dict[str, Metric]:
    """Where wind-up costs: the losses while the car is in a junction turn (tight, slow: the front
    axle travels a longer path than the rear one), from the energy integrals at the times the car's
    station enters and leaves each turn (the integrals are smooth: the output grid does not matter)."""
    turns = [c for c in route.corners if c.radius <= JUNCTION_RADIUS]
    station = np.maximum.accumulate(res.state("station"))
    m = {"junction_turns": Metric(float(len(turns)), "-", "junction turns on the route (radius <= 12 m)"),
         "junction_route_share": Metric(sum(c.s_end - c.s_start for c in turns) / float(route.s[-1]), "-",
                                        "share of the route in junction turns")}
    for name in JUNCTION_LOSSES:
        e = res.energy(name)
        total = 0.0
        for c in turns:
            ta, tb = np.interp([c.s_start, c.s_end], station, res.t, left=np.nan, right=np.nan)
            if np.isfinite(ta) and np.isfinite(tb):
                total += float(np.interp(tb, res.t, e) - np.interp(ta, res.t, e))
        m[f"junction_loss_{name}"] = Metric(total / 1e3, "kJ", f"loss in the junction turns: {name.replace('_', ' ')}")
    return m


def _breakdown_message(metrics: dict[str, Metric]) -> str:
    """Where this run's driveline and tyre energy went, in numbers from the run (the lab text refers
    to it instead of quoting figures)."""
    v = {k: x.value for k, x in metrics.items()}
    in_turns = sum(v[f"junction_loss_{n}"] for n in JUNCTION_LOSSES)
    return (f"Energy of this run: rear drive {v['loss_rear_diff']:.1f} kJ, coupling {v['loss_coupling']:.2f} kJ, "
            f"tyre slip {v['loss_tyre_longitudinal']:.1f} kJ longitudinal + {v['loss_tyre_lateral']:.1f} kJ lateral, "
            f"brakes {v['loss_brakes']:.0f} kJ. In the {v['junction_turns']:.0f} junction turns "
            f"({100 * v['junction_route_share']:.1f} % of the route) rear drive, coupling and tyres lost {in_turns:.2f} kJ "
            f"({v['junction_loss_tyre_longitudinal']:.2f} kJ of it longitudinal tyre slip). The cycle stops "
            f"{v['stops']:.0f} times.")


SPLIT_METRICS = (
    ("max_prop_speed_difference_split", "rad/s", "largest propshaft speed difference on the patch"),
    ("coupling_response_time", "s", "coupling torque at half its peak on the patch, after the slip speed rose through "
                                     "1 rad/s (the last time before the peak)"),
    ("max_speed_deficit_split", "km/h", "largest speed deficit against the cycle in the corner window"),
    ("patch_arrival_error", "m", "distance error when the cycle reaches the patch"),
)


def _split_metrics(car: AwdCar, ref: Reference, patch, res: SimulationResult) -> dict[str, Metric]:
    """The extrema in the corner window, from the solver's dense output every PEAK_STEP (``res.extra``,
    the same times in the cycle run and in the corner run): the same value on any output grid."""
    labels = {name: (unit, label) for name, unit, label in SPLIT_METRICS}

    def metric(name, value, note=""):
        return Metric(None if value is None else float(value), *labels[name], note=note)

    X, tf = res.extra, res.extra_t
    if tf.size == 0:
        return {n: metric(n, None, "the corner window is outside this run") for n in labels if n != "patch_arrival_error"}
    cp, rd = car.driveline.coupling, car.driveline.rear
    w = X[I_W:I_W + 4]
    dw = rd.ratio * 0.5 * (w[0] + w[1] - w[2] - w[3])
    capacity, _ = coupling_capacity(cp.code, X[I_CAP], dw, cp.capacity, cp.preload, cp.gain, cp.exponent, cp.threshold,
                                    cp.lag, 0.0)  # the capacity is the state (a command only moves its rate)
    torque = np.abs(coupling_element(X[I_TW], dw, capacity, cp.stiffness, cp.damping)[0])
    s = X[I_S]
    on = (s + car.cg_to_front >= patch.s_start) & (s - car.cg_to_rear <= patch.s_end)
    deficit = float(np.max(np.interp(tf, ref.t, ref.v) - X[3])) * KMH
    out = {"max_speed_deficit_split": metric("max_speed_deficit_split", max(deficit, 0.0))}
    if not on.any():
        note = "the car did not reach the patch in this window"
        return {**out, **{n: metric(n, None, note) for n in ("max_prop_speed_difference_split", "coupling_response_time")}}
    out["max_prop_speed_difference_split"] = metric("max_prop_speed_difference_split", np.abs(dw[on]).max())
    slipping = on & (np.abs(dw) >= 1.0)
    peak = torque[on].max()  # on.any(): checked above
    if not slipping.any() or peak <= 1.0:
        out["coupling_response_time"] = metric("coupling_response_time", None,
                                               "the slip speed stays below 1 rad/s" if not slipping.any()
                                               else "the coupling carries no torque")
    else:
        # the engagement that makes the peak: the last time before the peak that the slip speed rose
        # through 1 rad/s (a brief slip earlier on the patch, braking onto it, is another event)
        i_peak = int(np.flatnonzero(on)[np.argmax(torque[on])])
        rises = np.flatnonzero(slipping[1:i_peak + 1] & ~slipping[:i_peak]) + 1
        k = int(rises[-1]) if rises.size else int(np.argmax(slipping))
        half = np.flatnonzero(on & (torque >= 0.5 * peak) & (tf >= tf[k]))
        out["coupling_response_time"] = metric("coupling_response_time",
                                               tf[half[0]] - tf[k] if half.size else None,
                                               "" if half.size else "not after the slip speed passed 1 rad/s")
    return out


REJOIN_AFTER = 60.0  # s after the cycle leaves the patch: the stop by which every mode is back on the cycle


def split_stretch(ref: Reference, route: Route, t_start: float) -> tuple[float, float]:
    """The stretch the split friction disturbs: from the corner window's start to the middle of the
    cycle's first standstill that begins REJOIN_AFTER s after it leaves the patch (a front-wheel
    drive falls behind on the patch and catches up after it; standing still, every mode is back at
    the same place, at rest, with the engine idling). The cycle's end if there is none."""
    t_out = ref.time_at_distance(route.patch.s_end)
    still = ref.v <= 1e-3
    starts = ref.stop_indices()
    later = starts[ref.t[starts] >= t_out + REJOIN_AFTER]
    if later.size == 0:
        return t_start, float(ref.t[-1])
    a = int(later[0])
    b = a + int(np.argmax(~still[a:])) if (~still[a:]).any() else ref.t.size - 1
    return t_start, float(ref.t[(a + b) // 2])


def _outside_split_metrics(ref: Reference, route: Route, res: SimulationResult) -> dict[str, Metric]:
    """Engine work and speed tracking outside the split-friction stretch (:func:`split_stretch`): there
    every mode follows the cycle alike, so the engine work compares the drivelines at equal tracking
    (the front-wheel drive's catching up after the patch costs brake energy of its own)."""
    if res.extra_t.size == 0:
        return {}
    ta, tb = split_stretch(ref, route, float(res.extra_t[0]))
    t = res.t
    engine = res.energy("engine")
    work = (engine[-1] - engine[0]) - (np.interp(tb, t, engine) - np.interp(ta, t, engine))
    out = (t < ta) | (t > tb)
    v_err = (res.state("vx")[out] - res.outputs["v_ref"][out]) * KMH
    rejoin = float(abs(np.interp(tb, t, res.outputs["s_ref"]) - np.interp(tb, t, res.state("station"))))
    return {"engine_work_equal_tracking": Metric(float(work) / 1e3, "kJ", "engine work outside the split-friction stretch",
                                                 note=f"the cycle without {ta:.1f}..{tb:.1f} s (patch, and catching up "
                                                      "after it)"),
            "speed_rms_error_equal_tracking": Metric(float(np.sqrt(np.mean(v_err**2))), "km/h",
                                                     "speed tracking error (RMS) outside the split-friction stretch"),
            "distance_error_at_rejoin": Metric(rejoin, "m", "distance behind the cycle at the end of the stretch")}


def run_cycle(p: AwdParameters, i: CycleInputs, progress: ProgressFn = no_progress) -> Result:
    car, ref, route, res = simulate(p, i.coupling_mode, make_cycle(i), "cycle", progress)
    return _result(car, ref, route, res, "cycle")


def run_corner(p: AwdParameters, i: CornerInputs, progress: ProgressFn = no_progress) -> Result:
    car, ref, route, res = simulate(p, i.coupling_mode, builtin_cycle(i.cycle), "corner", progress)
    return _result(car, ref, route, res, "corner")


def run_coupling_map(p: AwdParameters, i: CouplingMapInputs, progress: ProgressFn = no_progress) -> Result:
    c = build_car(p, i.coupling_mode).driveline.coupling
    dw = np.linspace(-i.max_slip_speed, i.max_slip_speed, COUPLING_MAP_SAMPLES)
    series = [Series("coupling_torque", "N*m", c.steady_torque(dw), f"coupling torque ({i.coupling_mode}, slipping)")]
    for mode in COUPLING_MODES:
        series.append(Series(f"torque_{mode.replace('-', '_')}", "N*m", replace(c, mode=mode).steady_torque(dw),
                             f"coupling torque, {mode}"))
    progress(1.0)
    metrics = {"slip_speed_at_capacity": Metric(
        p.coupling_threshold + ((p.coupling_capacity - p.coupling_preload) / p.coupling_gain) ** (1.0 / p.coupling_exponent)
        if p.coupling_gain > 0 else None, "rad/s", "on-demand: slip speed where the torque reaches the capacity",
        note="dw_0 + ((T_max - T_pre) / k_w)^(1/n)" if p.coupling_gain > 0 else "gain 0: the torque stays at the preload")}
    return Result(metrics=metrics, datasets=[Dataset("map", Series("slip_speed", "rad/s", dw, "front - rear propshaft speed"),
                                                     series)])


# --------------------------------------------------------------------------------------------
# Output sizes (Experiment.output_points): exact, as Result.n_points counts _result's datasets, so the
# service refuses a run over VDLAB_MAX_OUTPUT_POINTS before simulating it. The route and its patch are
# built as the run builds them (cheap: ~20 ms for urban-1080, no simulation); the time grid is the one
# AwdSimulation.run returns whole (a failed integration returns no result at all).
# --------------------------------------------------------------------------------------------

ROUTE_COLUMNS = 4  # station, route_x, route_y, curvature
PATCH_COLUMNS = 6  # station, patch_x, patch_y, patch_heading, mu_left, mu_right (two rows: the patch's ends)


def _time_rows(t0: float, t1: float, dt: float) -> int:
    """Samples of AwdSimulation.run's output grid: round((t1 - t0)/dt) steps of dt from t0, those past t1
    dropped (the corner window 443.01..464.04 s is 1051.5 steps: 1052 samples, not 1053)."""
    t_out = t0 + dt * np.arange(int(round((t1 - t0) / dt)) + 1)
    return int(np.count_nonzero(t_out <= t1 + 1e-9))


def _window_points(p: AwdParameters, cycle: Cycle, window: str) -> int:
    # Remembered per car and cycle: building the route costs ~18 ms of the web process's CPU, on every
    # submission of an AWD run (cached reruns of a class included), for the same few answers.
    return _window_points_of(_key(p), cycle.name, cycle.time.tobytes(), cycle.speed.tobytes(), window)


@functools.lru_cache(maxsize=256)
def _window_points_of(p_json: str, name: str, time: bytes, speed: bytes, window: str) -> int:
    p = AwdParameters.model_validate_json(p_json)
    cycle = Cycle(name, np.frombuffer(time), np.frombuffer(speed))
    ref, route, _ = make_route(cycle, p)
    if window == "cycle":
        rows = _time_rows(0.0, cycle.duration, CYCLE_OUTPUT_STEP)
    elif route.patch is None:
        return 0  # the run refuses this cycle itself (no corner to drive)
    else:
        rows = _time_rows(*corner_window(ref, route, shift_times(p, ref)), CORNER_OUTPUT_STEP)
    route_rows = -(-route.s.size // _route_step(route))  # len(route.s[::step])
    patch = 2 * PATCH_COLUMNS if route.patch is not None else 0
    return rows * (1 + len(SIGNALS)) + route_rows * ROUTE_COLUMNS + patch  # one time series per signal


def cycle_points(p: AwdParameters, i: CycleInputs) -> int:
    return _window_points(p, make_cycle(i), "cycle")


def corner_points(p: AwdParameters, i: CornerInputs) -> int:
    return _window_points(p, builtin_cycle(i.cycle), "corner")


def coupling_map_points(p: AwdParameters, i: CouplingMapInputs) -> int:
    return COUPLING_MAP_SAMPLES * (2 + len(COUPLING_MODES))  # slip speed, the chosen mode, every mode


# --------------------------------------------------------------------------------------------
# Tasks (graded against the student's own car)
# --------------------------------------------------------------------------------------------


def _cycle_metric(p: AwdParameters, mode: str, name: str) -> float | None:
    car, ref, route, res = simulate(p, mode, builtin_cycle("urban-1080"), "cycle")
    return _metrics(car, ref, route, res, "cycle")[name].value


def _corner_metric(p: AwdParameters, mode: str, name: str) -> float | None:
    car, ref, route, res = simulate(p, mode, builtin_cycle("urban-1080"), "corner")
    return _metrics(car, ref, route, res, "corner")[name].value


def _extra_energy(p: AwdParameters, mode: str) -> float:
    """At equal tracking: the engine work outside the split-friction stretch (metric
    engine_work_equal_tracking), where every mode follows the cycle alike."""
    base = _cycle_metric(p, "off", "engine_work_equal_tracking")
    return 100.0 * (_cycle_metric(p, mode, "engine_work_equal_tracking") - base) / base


TASKS = [
    Task("coupling_loss_cycle", "Run urban-cycle (urban-1080) with the coupling on demand: the energy lost in the "
         "coupling over the whole cycle.", unit="kJ", rtol=0.05,
         reference=lambda p: _cycle_metric(p, "on-demand", "loss_coupling")),
    Task("extra_energy_on_demand", "Over urban-1080, at equal tracking (metric engine_work_equal_tracking: the cycle "
         "without the split-friction stretch): the extra engine work of on-demand four-wheel drive against "
         "front-wheel drive (coupling off), in percent of the front-wheel-drive engine work.", unit="%", atol=0.05,
         reference=lambda p: _extra_energy(p, "on-demand")),
    Task("extra_energy_locked", "Over urban-1080, at equal tracking (engine_work_equal_tracking): the extra engine "
         "work with the coupling locked against front-wheel drive, in percent.", unit="%", atol=0.15,
         reference=lambda p: _extra_energy(p, "locked")),
    Task("max_prop_speed_difference_off", "split-mu-corner with the coupling off: the largest front-rear propshaft "
         "speed difference on the patch.", unit="rad/s", rtol=0.05,
         reference=lambda p: _corner_metric(p, "off", "max_prop_speed_difference_split")),
    Task("max_prop_speed_difference_on_demand", "split-mu-corner with the coupling on demand: the largest front-rear "
         "propshaft speed difference on the patch.", unit="rad/s", rtol=0.05,
         reference=lambda p: _corner_metric(p, "on-demand", "max_prop_speed_difference_split")),
]

# --------------------------------------------------------------------------------------------
# The lab
# --------------------------------------------------------------------------------------------

METRICS = [MetricSpec("engine_work", "kJ", "engine work")] + [
    MetricSpec(f"loss_{n}", "kJ", f"loss: {n.replace('_', ' ')}") for n in LOSS_NAMES] + [
    MetricSpec("driveline_loss", "kJ"), MetricSpec("driveline_loss_share", "-"),
    MetricSpec("kinetic_energy_change", "kJ"), MetricSpec("energy_balance_error", "-"),
    MetricSpec("speed_rms_error", "km/h"), MetricSpec("max_lateral_deviation", "m"),
    MetricSpec("stops", "-"), MetricSpec("junction_turns", "-"), MetricSpec("junction_route_share", "-")] + [
    MetricSpec(f"junction_loss_{n}", "kJ") for n in JUNCTION_LOSSES] + [MetricSpec("engine_work_equal_tracking", "kJ"),
    MetricSpec("speed_rms_error_equal_tracking", "km/h"), MetricSpec("distance_error_at_rejoin", "m")] + [MetricSpec(n, u) for n, u, _ in SPLIT_METRICS]

LOSS_POWERS = [f"P_{n}" for n in LOSS_NAMES]
ROUTE_LABELS = {"y": "car's path", "route_y": "route (lane centre)"}
PLOTS_CYCLE = [
    Plot("speed", "Speed and reference over the cycle", "time", ["speed", "speed_ref"]),
    Plot("coupling_speeds", "Coupling input and output speed (paper fig. 10)", "time",
         ["prop_front_speed", "prop_rear_speed"], y2=["prop_speed_difference"]),
    Plot("coupling_torque", "Coupling torque", "time", ["coupling_torque", "coupling_capacity"]),
    Plot("loss_powers", "Loss powers (stacked)", "time", LOSS_POWERS, mode="stacked"),
    Plot("energies", "Cumulative energy per part", "time", [f"E_{n}" for n in ENERGY_NAMES]),
    Plot("energy_parts", "Energy lost per part over the cycle", "time", [f"E_{n}" for n in LOSS_NAMES], mode="bars"),
    Plot("route", "Route (x-y) and the car's path", "time", ["y", "route_y"], x="x", labels=ROUTE_LABELS),
]
PLOTS_CORNER = [
    Plot("coupling_speeds", "Coupling input and output speed on split friction (paper fig. 10)", "time",
         ["prop_front_speed", "prop_rear_speed"], y2=["prop_speed_difference"]),
    Plot("wheel_speeds", "Wheel speeds", "time", [f"w_{w}" for w in WHEELS]),
    Plot("torques", "Drive torque per wheel and coupling torque", "time",
         [f"drive_torque_{w}" for w in WHEELS] + ["coupling_torque"]),
    Plot("shares", "Torque distribution: front share, left share of the front axle", "time",
         ["front_torque_share", "left_torque_share_front"]),
    Plot("yaw", "Yaw rate, body slip angle, lateral deviation", "time", ["yaw_rate", "body_slip_angle"],
         y2=["lateral_deviation"]),
    Plot("speed", "Speed and reference", "time", ["speed", "speed_ref"]),
    Plot("route", "Path through the corner", "time", ["y", "route_y"], x="x", labels=ROUTE_LABELS),
]
ANIMATION = Animation(
    kind="car-route", dataset="time",
    signals={"x": "x", "y": "y", "heading": "heading",
             **{f"slip_{w}": f"slip_{w}" for w in WHEELS}, **{f"torque_{w}": f"drive_torque_{w}" for w in WHEELS},
             "speed": "speed", "coupling_torque": "coupling_torque"},
    options={"route_dataset": "route", "route_x": "route_x", "route_y": "route_y", "patch_dataset": "patch",
             "length": 4.4, "width": 1.8, "wheelbase": 2.65, "track": 1.55,
             "events": [{"label": "gear shift", "signal": "gear"}]})

LAB = Lab(
    id="awd-coupling",
    title="AWD torque on demand: losses over a cycle, split friction in a corner",
    summary="A four-wheel-drive car with open differentials and a controllable coupling drives an 18-minute urban "
            "cycle: the loss of every driveline part, the extra energy of on-demand and locked four-wheel drive "
            "against front-wheel drive, and the coupling's speeds and torques when one side of a corner is slippery.",
    # 2: the compiled right-hand side (models/vehicles/awd_kernel.py) rounds differently, so the solver
    # takes other steps and results move by ~1e-3 relative: cached version-1 runs are not served again
    # 3 (issue 22): R83's ECE-15, cycles linear between breakpoints; an on-demand coupling that acts on
    # demand (new parameters coupling_exponent, coupling_threshold; new defaults), the coupling as a
    # friction element with shaft compliance; an urban route (junction turns and bends); extrema from
    # the dense output; the corner from the cycle's own state; extra energy at equal tracking. Every
    # result moves: cached runs are not served again, and stored parameter sets keep model_version "2"
    # (their reference answers were computed by version 2; a teacher re-rolls or re-sets them)
    version="3",
    # loads the numba kernels (car, tyres, driveline): a forked run without them pays ~0.3 s CPU to load them
    warm_up="split-mu-corner",
    parameters=AwdParameters,
    experiments=[
        Experiment("coupling-map", "Coupling map", "Coupling torque against front-rear slip speed for the chosen "
                   "mode and your settings (cheap: no simulation).", CouplingMapInputs, run_coupling_map, output_points=coupling_map_points,
                   signals=[SignalSpec("coupling_torque", "N*m")], metrics=[MetricSpec("slip_speed_at_capacity", "rad/s")],
                   plots=[Plot("map", "Coupling torque against slip speed", "map",
                               ["coupling_torque", "torque_off", "torque_on_demand", "torque_locked", "torque_active"])]),
        Experiment("urban-cycle", "Urban cycle", "The driver follows the cycle's speed and the route's corners; one "
                   "corner has a split-friction patch. Run it with the coupling off, on demand and locked.",
                   CycleInputs, run_cycle, signals=SIGNALS, metrics=METRICS, plots=PLOTS_CYCLE, animation=ANIMATION,
                   # wall time: a cycle takes about 1 s compiled, plus up to ~15 s of one-off numba compile in a
                   # fresh install on a loaded machine; 120 s keeps a stuck run from holding a worker for long
                   duration=lambda i: make_cycle(i).duration, max_duration=MAX_CYCLE_DURATION, wall_time_s=120.0,
                   output_points=cycle_points, output_inputs=("cycle", "custom_time"),
                   data_inputs=("custom_time", "custom_speed")),  # a cycle's points, not sweep values
        Experiment("split-mu-corner", "Split-friction corner", "The corner with the split-friction patch alone "
                   "(20-60 s, same car, started from the cycle run's own state at the window's start: the same values "
                   "as the cycle there).", CornerInputs, run_corner,
                   signals=SIGNALS, metrics=METRICS, plots=PLOTS_CORNER, animation=ANIMATION,
                   duration=lambda i: CORNER_MAX_DURATION, output_points=corner_points),
    ],
    tasks=TASKS,
    text_file=TEXTS_DIR / "awd-coupling.md",
    parts=ENERGY_NAMES,  # each part one colour in the power, energy and bar plots
    diagram=[
        {"id": "engine", "kind": "Engine", "label": "engine: full-load torque over speed, idle 85 rad/s", "to": "gearbox"},
        {"id": "gearbox", "kind": "Gearbox", "label": "gearbox i_g (5 gears, shift schedule), eta_g", "to": "front_diff"},
        {"id": "front_diff", "kind": "OpenDifferential", "label": "front differential i_f, eta_f (open)",
         "to": "front_wheels,ptu"},
        {"id": "front_wheels", "kind": "Wheel", "label": "front wheels: inertia, Magic Formula tyres", "to": "body"},
        {"id": "ptu", "kind": "IdealGear", "label": "power take-off (ratio i_r): front propshaft w_pf", "to": "coupling"},
        {"id": "coupling", "kind": "Coupling", "label": "coupling: off / on demand (T_pre + k_w max(|dw| - dw_0, 0)^n, "
                                                        "lag tau_p) / locked; plates in series with the shafts' compliance",
         "to": "rear_diff"},
        {"id": "rear_diff", "kind": "OpenDifferential", "label": "rear propshaft w_pr, rear differential i_r, eta_r (open)",
         "to": "rear_wheels"},
        {"id": "rear_wheels", "kind": "Wheel", "label": "rear wheels: inertia, Magic Formula tyres with relaxation",
         "to": "body"},
        {"id": "body", "kind": "Body", "label": "planar body: x, y, yaw; load transfer; drag"},
    ],
)
