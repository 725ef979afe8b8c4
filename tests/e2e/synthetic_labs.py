"""Two small labs made for the browser tests, so the lab page is tested on declarations alone.

``e2e-driveline``: the rigid two-inertia clutch start (constant clutch torque), animated as a
driveline. ``e2e-topview``: straight-line braking of a point-mass vehicle whose front wheels lock
on a low-friction patch, animated as a vehicle top view. Neither needs any frontend code: that is
the point (every later lab must appear from its declarations plus its animation kind).
Worker processes import this module by the run functions' module name.
"""

from __future__ import annotations

import time

import numpy as np

from labs.base import (
    Animation,
    Dataset,
    Experiment,
    ExperimentInputs,
    Lab,
    Metric,
    MetricSpec,
    ParameterSet,
    Plot,
    Result,
    Series,
    SignalSpec,
    Task,
    param,
)


class DrivelineParams(ParameterSet):
    engine_inertia: float = param(0.5, unit="kg*m^2", description="engine and clutch disc inertia", gt=0, le=10,
                                  gen=(0.3, 0.8, 0.05), symbol="J_1")
    vehicle_inertia: float = param(2.0, unit="kg*m^2", description="vehicle inertia referred to the clutch",
                                   gt=0, le=100, gen=(1.0, 4.0, 0.1), symbol="J_2")
    clutch_torque: float = param(150.0, unit="N*m", description="clutch torque while slipping", gt=0, le=2000,
                                 gen=(100, 200, 5), symbol="M_K")
    engine_torque: float = param(100.0, unit="N*m", description="engine torque", ge=0, le=2000, symbol="M_e")
    engine_speed_initial: float = param(150.0, unit="rad/s", description="engine speed at the start", gt=0, le=800,
                                        hidden=True, gen=(120, 180, 5), symbol=r"\omega_0")


class StartInputs(ExperimentInputs):
    duration: float = param(2.0, unit="s", description="simulated time", gt=0, le=20)
    with_backlash: bool = param(False, unit="-", description="show a backlash gap")
    worker_hold: float = param(0.0, unit="s", description="keep the worker busy this long (tests of queued runs)",
                               ge=0, le=10)


def lockup_time(p: DrivelineParams) -> float:
    a1 = (p.engine_torque - p.clutch_torque) / p.engine_inertia
    a2 = p.clutch_torque / p.vehicle_inertia
    return p.engine_speed_initial / (a2 - a1)


def start_run(p: DrivelineParams, i: StartInputs, progress) -> Result:
    if i.worker_hold:
        time.sleep(i.worker_hold)
    t = np.linspace(0.0, i.duration, 401)
    tl = lockup_time(p)
    a1 = (p.engine_torque - p.clutch_torque) / p.engine_inertia
    a2 = p.clutch_torque / p.vehicle_inertia
    a_lock = p.engine_torque / (p.engine_inertia + p.vehicle_inertia)
    w_lock = p.engine_speed_initial + a1 * tl
    slipping = t < tl
    w1 = np.where(slipping, p.engine_speed_initial + a1 * t, w_lock + a_lock * (t - tl))
    w2 = np.where(slipping, a2 * t, w_lock + a_lock * (t - tl))
    mc = np.where(slipping, p.clutch_torque, p.vehicle_inertia * a_lock)
    gap = 0.02 * np.sin(2 * np.pi * 3 * t) * (1.0 if i.with_backlash else 0.0)
    progress(0.5)
    energy = p.clutch_torque * (p.engine_speed_initial * tl + 0.5 * (a1 - a2) * tl**2)
    return Result(
        metrics={
            "lockup_time": Metric(float(tl), "s", "lock-up time"),
            "clutch_energy": Metric(float(energy), "J", "clutch friction energy"),
            "shuffle_frequency": Metric(None, "Hz", "shuffle frequency", note="rigid shaft: no shuffle"),
        },
        datasets=[Dataset("time", Series("time", "s", t, "time"), [
            Series("omega_1", "rad/s", w1, "engine speed"),
            Series("omega_2", "rad/s", w2, "vehicle speed (clutch side)"),
            Series("clutch_torque", "N*m", mc, "clutch torque"),
            Series("backlash_gap", "rad", gap, "position in the backlash gap"),
        ])],
    )


DRIVELINE = Lab(
    id="e2e-driveline",
    title="Clutch start (browser-test lab)",
    summary="Two inertias coupled by a slipping clutch until they lock.",
    version="1",
    parameters=DrivelineParams,
    experiments=[Experiment(
        "vehicle-start", "Vehicle start", "Close the clutch at $t = 0$ with constant torque $M_K$.", StartInputs, start_run,
        signals=[SignalSpec("omega_1", "rad/s", "engine speed"), SignalSpec("omega_2", "rad/s", "vehicle speed")],
        metrics=[MetricSpec("lockup_time", "s", "lock-up time"), MetricSpec("clutch_energy", "J", "clutch friction energy"),
                 MetricSpec("shuffle_frequency", "Hz", "shuffle frequency")],
        plots=[Plot("speeds", "Speeds", "time", ["omega_1", "omega_2"]),
               Plot("torque", "Clutch torque", "time", ["clutch_torque"], y2=["backlash_gap"])],
        animation=Animation("driveline", "time", {"omega_engine": "omega_1", "omega_vehicle": "omega_2",
                                                  "clutch_torque": "clutch_torque", "backlash_gap": "backlash_gap"},
                            {"backlash": 0.04}),
    )],
    tasks=[
        Task("lockup_time", "The lock-up time $t_L = \\frac{\\omega_0}{M_K/J_2 - (M_e - M_K)/J_1}$", unit="s", rtol=0.02,
             reference=lockup_time),
        Task("j_total", "The total inertia $J_1 + J_2$", unit="kg*m^2", rtol=0.01,
             reference=lambda p: p.engine_inertia + p.vehicle_inertia),
    ],
    diagram=[{"id": "engine", "kind": "torque_source", "label": "engine torque"},
             {"id": "j1", "kind": "inertia", "label": "engine J1"},
             {"id": "clutch", "kind": "clutch", "label": "clutch"},
             {"id": "j2", "kind": "inertia", "label": "vehicle J2"}],
)
DRIVELINE.texts = lambda: {  # type: ignore[method-assign]
    "explore": "Two inertias $J_1$ and $J_2$ meet in a clutch.\n\n$$J_1 \\dot\\omega_1 = M_e - M_K$$\n\n"
               "While the clutch slips, $J_2 \\dot\\omega_2 = M_K$.",
    "execute": "Run the start and look at the speeds.",
    "evaluate": "Answer with your own parameters.",
}


class BrakingParams(ParameterSet):
    initial_speed: float = param(20.0, unit="m/s", description="speed when braking starts", gt=0, le=60)
    deceleration: float = param(6.0, unit="m/s^2", description="deceleration on dry road", gt=0, le=12)


class BrakingInputs(ExperimentInputs):
    patch_start: float = param(10.0, unit="m", description="where the icy patch starts", ge=0, le=500)


def braking_run(p: BrakingParams, i: BrakingInputs, progress) -> Result:
    t_stop = p.initial_speed / p.deceleration
    t = np.linspace(0.0, t_stop, 300)
    v = p.initial_speed - p.deceleration * t
    x = p.initial_speed * t - 0.5 * p.deceleration * t**2
    y = 0.05 * x
    yaw = np.full_like(t, 0.02)
    lock = ((x > i.patch_start) & (x < i.patch_start + 15)).astype(float)
    return Result(
        metrics={"stopping_distance": Metric(float(x[-1]), "m", "stopping distance")},
        datasets=[Dataset("time", Series("time", "s", t), [
            Series("x", "m", x, "position"), Series("y", "m", y, "lateral position"), Series("yaw", "rad", yaw, "yaw angle"),
            Series("speed", "m/s", v, "speed"), Series("lock_front", "-", lock, "front wheels locked")])],
    )


TOPVIEW = Lab(
    id="e2e-topview",
    title="Braking on a patch (browser-test lab)",
    summary="A vehicle brakes; its front wheels lock on an icy patch.",
    version="1",
    parameters=BrakingParams,
    experiments=[Experiment(
        "brake", "Straight-line braking", "Brake from the initial speed to standstill.", BrakingInputs, braking_run,
        metrics=[MetricSpec("stopping_distance", "m", "stopping distance")],
        plots=[Plot("speed", "Speed", "time", ["speed"], y2=["lock_front"]), Plot("path", "Path", "time", ["y"], x="x")],
        animation=Animation("vehicle-topview", "time", {"x": "x", "y": "y", "yaw": "yaw", "speed": "speed",
                                                        "lock_front": "lock_front"},
                            {"length": 4.5, "width": 1.8, "friction_patches": [{"x0": 10, "x1": 25, "mu": 0.1}]}),
    )],
    tasks=[Task("distance", "The stopping distance", unit="m", rtol=0.01,
                reference=lambda p: p.initial_speed**2 / (2 * p.deceleration))],
)


LABS = [DRIVELINE, TOPVIEW]
