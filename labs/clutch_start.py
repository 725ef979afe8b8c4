"""Lab "clutch-start": a friction-disc clutch during a vehicle start (KTH course, exercise 1).

The driveline is assembled from :mod:`models.rotational` components, exactly as in the Modelica
model of the course (figures 3 and 4 of the paper):

    ConstantTorque(Me) -> Inertia J1 (engine) -> Clutch -> [Inertia J_d (disc) -> SpringDamper or
    ElastoBacklash (drive shaft)] -> IdealGear(i) -> Inertia m*r^2 (vehicle at the wheel)
    [+ rolling resistance (a brake to the ground) + aerodynamic drag]

Everything the student sees is referred to the clutch shaft: J2 = m*r^2/i^2, omega_2 is the
speed of the gear input. The disc inertia J_d = 0.02*J1 only exists with a flexible shaft (a
sliding clutch needs an inertia on each side of the shaft).
"""

from __future__ import annotations

import math
import re
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from labs.base import (
    TEXTS_DIR,
    Animation,
    Dataset,
    Experiment,
    ExperimentInputs,
    Lab,
    LabError,
    Metric,
    MetricSpec,
    ParameterSet,
    Plot,
    ProgressFn,
    Result,
    Series,
    SignalSpec,
    Table,
    Task,
    grid_points,
    no_progress,
    param,
)
from labs.model_answers import ModelTask, OutputCheck
from models.rotational import STUCK, Fixed, Inertia, Model, ModelError
from models.rotational import Result as RotationalResult
from models.rotational.document import CompiledDocument, DocumentInvalid, compile_document
from models.rotational.analytic import clutch_start, clutch_start_speeds

DISC_INERTIA_FRACTION = 0.02  # J_d / J1, clutch disc + gearbox input (flexible shaft only)
ROLLING_COEFFICIENT = 0.012  # f_r (-), road load only
GRAVITY = 9.81  # m/s^2
AIR_DENSITY = 1.2  # kg/m^3
DRAG_AREA = 0.65  # c_d*A (m^2)
RTOL, ATOL, DT_OUT = 1e-5, 1e-6, 1e-3  # integration tolerances and output interval

# --------------------------------------------------------------------------------------------
# Parameters and inputs
# --------------------------------------------------------------------------------------------


class ClutchStartParameters(ParameterSet):
    engine_inertia: float = param(0.25, unit="kg*m^2", symbol="J_1", gt=0, le=10, gen=(0.22, 0.30, 0.01),
                                  description="engine and flywheel inertia")
    vehicle_mass: float = param(1500.0, unit="kg", symbol="m", gt=0, le=60000, gen=(1200, 1800, 50),
                                description="vehicle mass")
    wheel_radius: float = param(0.31, unit="m", symbol="r", gt=0, le=2, gen=(0.29, 0.33, 0.01),
                                description="rolling radius of the driven wheels")
    gear_ratio: float = param(11.5, unit="-", symbol="i", gt=0, le=100, gen=(10, 13, 0.5),
                              description="total ratio engine to wheel (gearbox x final drive)")
    engine_torque: float = param(110.0, unit="N*m", symbol="M_e", ge=0, le=5000, gen=(100, 120, 5),
                                 description="constant engine torque during the start")
    clutch_torque: float = param(150.0, unit="N*m", symbol="M_K", ge=0, le=20000, gen=(140, 160, 5),
                                 description="clutch capacity (sliding torque when fully engaged)")
    engine_speed_initial: float = param(200.0, unit="rad/s", symbol="\\omega_{10}", ge=0, le=1200,
                                        gen=(170, 230, 5), description="engine speed when the clutch engages")
    shaft_stiffness: float = param(150.0, unit="N*m/rad", symbol="c", gt=0, le=1e6, gen=(50, 350, 10),
                                   description="drive shaft torsional stiffness, referred to the clutch side")
    shaft_damping: float = param(0.5, unit="N*m*s/rad", symbol="d", ge=0, le=1e4, gen=(0.2, 1.0, 0.1),
                                 description="drive shaft damping, referred to the clutch side")
    backlash: float = param(0.05, unit="rad", symbol="b", ge=0, le=2, gen=(0.02, 0.10, 0.01),
                            description="total backlash of the transmission, referred to the clutch side")
    assigned_ramp_time: float = param(0.5, unit="s", symbol="T_{ramp}", ge=0, le=20, teacher_set=True,
                                      description="clutch ramp time the teacher sets for the friction-energy task")


class VehicleStartInputs(ExperimentInputs):
    clutch_ramp_time: float = param(0.0, unit="s", ge=0, le=20, description="time to ramp the clutch from 0 to full (0 = step)")
    clutch_engage_time: float = param(0.0, unit="s", ge=0, le=20, description="time the clutch starts to engage")
    flexible_shaft: bool = Field(False, description="elastic drive shaft (shuffle)")
    with_backlash: bool = Field(False, description="backlash in the transmission (shunt); implies a flexible shaft")
    lash_at_start: Literal["coast", "centre"] = Field(
        "coast", description="where the backlash rests when the car stands: against the coast flank (the whole "
                             "gap b to cross before the drive flanks meet) or in the centre of the gap (b/2)")
    road_load: bool = Field(False, description="rolling resistance and aerodynamic drag on the vehicle")
    duration: float = param(3.0, unit="s", gt=0, le=60, description="simulated time")

    @field_validator("clutch_ramp_time")
    @classmethod
    def _step_or_resolvable_ramp(cls, value: float) -> float:
        check_ramp_time(value)
        return value


MIN_RAMP_TIME = 1e-4  # s: shorter ramps are steps to the solver (its event times cannot resolve them)


def check_ramp_time(value: float) -> None:
    if 0 < value < MIN_RAMP_TIME:
        raise ValueError(f"a ramp time must be 0 (a step) or at least {MIN_RAMP_TIME} s")


SWEEP_VARIABLES = ("clutch_ramp_time", "backlash", "shaft_stiffness", "clutch_torque")
_SWEEP_BOUNDS = {"clutch_ramp_time": (0.0, 20.0, True), "backlash": (0.0, 2.0, True),
                 "shaft_stiffness": (0.0, 1e6, False), "clutch_torque": (0.0, 20000.0, True)}
_SWEEP_UNITS = {"clutch_ramp_time": "s", "backlash": "rad", "shaft_stiffness": "N*m/rad", "clutch_torque": "N*m"}


class SweepInputs(VehicleStartInputs):
    variable: Literal["clutch_ramp_time", "backlash", "shaft_stiffness", "clutch_torque"] = Field(
        "clutch_ramp_time", description="the parameter or input that is varied")
    values: list[float] = Field(default_factory=lambda: [0.0, 0.25, 0.5, 1.0], min_length=1, max_length=25,
                                description="values of the swept variable (at most 25)")

    @field_validator("values")
    @classmethod
    def _in_bounds(cls, values: list[float], info) -> list[float]:
        var = info.data.get("variable", "clutch_ramp_time")
        low, high, low_incl = _SWEEP_BOUNDS[var]
        for v in values:
            if var == "clutch_ramp_time":
                check_ramp_time(v)
            if not (math.isfinite(v) and (v >= low if low_incl else v > low) and v <= high):
                rel = ">=" if low_incl else ">"
                raise ValueError(f"{var} value {v} out of range: need {rel} {low} and <= {high}")
        return values


# --------------------------------------------------------------------------------------------
# The model
# --------------------------------------------------------------------------------------------


def vehicle_inertia(p: ClutchStartParameters) -> float:
    """J2 = m*r^2/i^2, the vehicle mass seen at the clutch shaft."""
    return p.vehicle_mass * p.wheel_radius**2 / p.gear_ratio**2


def road_load_torques(p: ClutchStartParameters) -> tuple[float, float]:
    """(rolling resistance torque at the wheel, drag coefficient k with tau = -k*w|w| at the wheel)."""
    return (ROLLING_COEFFICIENT * p.vehicle_mass * GRAVITY * p.wheel_radius,
            0.5 * AIR_DENSITY * DRAG_AREA * p.wheel_radius**3)


def model_parameters(p: ClutchStartParameters) -> dict[str, float]:
    """What a student's model document may reference as ``"$name"``: the parameter set and the quantities
    derived from it that the driveline is built of (each derived once, here)."""
    rolling, drag = road_load_torques(p)
    return {**{k: float(v) for k, v in p.model_dump().items()},
            "vehicle_inertia": vehicle_inertia(p), "wheel_inertia": p.vehicle_mass * p.wheel_radius**2,
            "disc_inertia": DISC_INERTIA_FRACTION * p.engine_inertia, "disc_angle_coast": -p.backlash / 2,
            "rolling_torque": rolling, "drag_tau_nominal": -drag}


def vehicle_start_document(i: VehicleStartInputs) -> dict[str, object]:
    """The driveline of one vehicle start as a model document (:mod:`models.rotational.document`), its
    values the student's parameters by name (see :func:`model_parameters`): the model a student builds in
    the driveline builder, step by step, is this one.

    ConstantTorque(M_e) -> engine J1 -> Clutch (step or ramp command) -> [disc J_d -> SpringDamper or
    ElastoBacklash] -> gear input (massless) -> IdealGear(i) -> vehicle m r^2 [+ rolling resistance as a
    Brake and quadratic drag]. At rest the lash lies against a flank; on the coast flank the disc side is
    b/2 behind the centre of the gap (phi_rel = phi_gear - phi_disc = +b/2) and must turn through b before
    the drive flanks meet (see lash_at_start).
    """
    flexible = i.flexible_shaft or i.with_backlash
    if i.clutch_ramp_time > 0:
        command = {"signal": "ramp", "height": 1.0, "duration": i.clutch_ramp_time, "start_time": i.clutch_engage_time}
    else:
        command = {"signal": "step", "height": 1.0, "start_time": i.clutch_engage_time}
    comps: list[dict[str, object]] = [
        {"name": "engine", "type": "Inertia", "parameters": {"J": "$engine_inertia", "w": "$engine_speed_initial"}},
        {"name": "gear_input", "type": "Inertia", "parameters": {"J": 0.0}},  # tied to the vehicle by the gear
        {"name": "vehicle", "type": "Inertia", "parameters": {"J": "$wheel_inertia"}},
        {"name": "engine_torque", "type": "ConstantTorque", "parameters": {"tau_constant": "$engine_torque"}},
        {"name": "gear", "type": "IdealGear", "parameters": {"ratio": "$gear_ratio"}},
    ]
    conns = [["engine_torque.flange", "engine.flange_a"], ["gear_input.flange_b", "gear.flange_a"],
             ["gear.flange_b", "vehicle.flange_a"]]
    if flexible:
        lash = "$disc_angle_coast" if i.with_backlash and i.lash_at_start == "coast" else 0.0
        comps.append({"name": "disc", "type": "Inertia", "parameters": {"J": "$disc_inertia", "phi": lash}})
        if i.with_backlash:
            comps.append({"name": "shaft", "type": "ElastoBacklash", "parameters": {
                "c": "$shaft_stiffness", "d": "$shaft_damping", "b": "$backlash"}})
        else:
            comps.append({"name": "shaft", "type": "SpringDamper", "parameters": {
                "c": "$shaft_stiffness", "d": "$shaft_damping"}})
        conns += [["clutch.flange_b", "disc.flange_a"], ["disc.flange_b", "shaft.flange_a"],
                  ["shaft.flange_b", "gear_input.flange_a"]]
    else:
        conns.append(["clutch.flange_b", "gear_input.flange_a"])
    comps.append({"name": "clutch", "type": "Clutch", "parameters": {
        "fn_max": "$clutch_torque", "mu_pos": 1.0, "normal_force": command}})
    conns.append(["engine.flange_b", "clutch.flange_a"])
    if i.road_load:
        comps += [{"name": "rolling_resistance", "type": "Brake", "parameters": {"fn_max": "$rolling_torque", "mu_pos": 1.0}},
                  {"name": "drag", "type": "QuadraticSpeedDependentTorque", "parameters": {
                      "tau_nominal": "$drag_tau_nominal", "w_nominal": 1.0, "TorqueDirection": False}}]
        conns += [["vehicle.flange_b", "rolling_resistance.flange_a"], ["drag.flange", "vehicle.flange_b"]]
    outputs = ["engine.w", "gear_input.w", "vehicle.w", "clutch.tau", "clutch.mode", "clutch.energy", "gear.tau"]
    if flexible:
        outputs += ["shaft.tau", "shaft.phi_rel", "shaft.w_rel"]
    return {"schema": "vdlab.rotational-model", "version": 1, "name": "Vehicle start", "components": comps,
            "connections": conns, "outputs": outputs,
            "experiment": {"stop_time": i.duration, "tolerance": RTOL, "interval": DT_OUT}}


def build_model(p: ClutchStartParameters, i: VehicleStartInputs) -> tuple[Model, dict[str, object]]:
    """The driveline as a :class:`models.rotational.Model` (from :func:`vehicle_start_document`) and that document."""
    document = vehicle_start_document(i)
    try:
        return compile_document(document, model_parameters(p)).model, document
    except DocumentInvalid as err:  # parameters outside what the components accept (bounds of the parameter set)
        raise LabError(f"the driveline could not be built: {err}") from err


def _lockup(t: np.ndarray, mode: np.ndarray, t_engage: float) -> tuple[float | None, str]:
    """Start of the final stuck interval (the clutch stays locked to the end of the run)."""
    stuck = (mode == STUCK) & (t >= t_engage)
    if not stuck.any():
        return None, ""
    if not stuck[-1]:
        first = float(t[np.argmax(stuck)])
        return None, f"the clutch locked at t = {first:.4g} s but slipped again and is not locked at the end"
    not_stuck = np.nonzero(~stuck)[0]
    k = not_stuck[-1] + 1 if not_stuck.size else 0
    return float(t[k]), ""


def _event_text(what: str) -> str:
    """A solver event as the student reads it: "clutch: w_rel = 0 -> stuck" becomes
    "clutch: $\\omega_{rel} = 0$ → stuck", "edge -b/2" becomes "edge $-b/2$" (maths as in the text)."""
    what = what.replace("w_rel = 0", "$\\omega_{rel} = 0$").replace(" -> ", " → ")
    what = re.sub(r"contact -$", "contact (drive flanks)", re.sub(r"contact \+$", "contact (coast flanks)", what))
    return re.sub(r"edge ([+-]?)b/2", r"edge $\1b/2$", what)


def _shuffle_frequency(t: np.ndarray, w_rel: np.ndarray, t_lock: float) -> tuple[float | None, str]:
    sel = t > t_lock + 1e-9
    tt, ww = t[sel], w_rel[sel]
    keep = np.concatenate([[True], np.diff(tt) > 0])
    tt, ww = tt[keep], ww[keep]
    s = np.sign(ww)
    idx = np.nonzero(s[:-1] * s[1:] < 0)[0]
    if idx.size < 3:
        return None, "fewer than 3 zero crossings of the shaft's relative speed after lock-up (increase duration)"
    tc = tt[idx] - ww[idx] * (tt[idx + 1] - tt[idx]) / (ww[idx + 1] - ww[idx])
    return float((tc.size - 1) / (2.0 * (tc[-1] - tc[0]))), ""


def _shunt(t: np.ndarray, jerk: np.ndarray, alpha: np.ndarray, w_rel: np.ndarray, clutch_mode: np.ndarray,
           events: list[tuple[float, str]], p: ClutchStartParameters) -> tuple[Metric, Metric]:
    """The shunt: the jerk and the acceleration peak of the vehicle at a backlash contact.

    After each "gap -> contact" event the window runs from the contact to the first change of sign
    of the jerk (the first acceleration peak the impact causes), at most half a period of the contact
    oscillation (shaft stiffness between the inertia that closed the gap -- the disc while the clutch
    slides, engine and disc when it is stuck -- and J_2) and at most to the next event. Each metric
    is the largest over all contacts; the note names the contact and its impact speed.
    """
    J1, Jd, J2 = p.engine_inertia, DISC_INERTIA_FRACTION * p.engine_inertia, vehicle_inertia(p)
    times = [te for te, _ in events]
    peaks = []  # (jerk peak, acceleration peak, time, flank, impact speed)
    for n, (te, what) in enumerate(events):
        if not (what.startswith("shaft:") and "-> contact" in what):
            continue
        k0 = int(np.searchsorted(t, te, side="right")) - 1  # the first point of the contact segment
        J_up = J1 + Jd if clutch_mode[k0] == STUCK else Jd
        half_period = math.pi / math.sqrt(p.shaft_stiffness * (1.0 / J_up + 1.0 / J2))
        t_stop = min(te + half_period, times[n + 1] if n + 1 < len(times) else t[-1])
        k1 = max(k0 + 1, min(int(np.searchsorted(t, t_stop, side="right")) - 1, t.size - 1))
        s0 = np.sign(jerk[k0])
        flips = np.nonzero(np.sign(jerk[k0 + 1:k1 + 1]) == -s0)[0] if s0 != 0 else np.array([], dtype=int)
        win = slice(k0, (k0 + 1 + int(flips[0]) if flips.size else k1) + 1)
        flank = "drive" if what.endswith("contact -") else "coast"
        peaks.append((float(np.max(np.abs(jerk[win]))), float(np.max(np.abs(alpha[win]))), te, flank,
                      float(abs(w_rel[k0]))))
    name_j, name_a = "shunt: jerk at the backlash contact", "shunt: acceleration peak at the backlash contact"
    if not peaks:
        why = "no backlash contact in this run (switch on with backlash)"
        return Metric(None, "rad/s^3", name_j, note=why), Metric(None, "rad/s^2", name_a, note=why)

    def where(pk) -> str:
        return f"{pk[3]} flanks meet at $t = {pk[2]:.4f}$ s with a relative speed of {pk[4]:.3g} rad/s"

    pj, pa = max(peaks, key=lambda pk: pk[0]), max(peaks, key=lambda pk: pk[1])
    return (Metric(pj[0], "rad/s^3", name_j, note=where(pj)),
            Metric(pa[1], "rad/s^2", name_a, note=where(pa) + "; largest $|\\alpha_2|$ up to the first peak after it"))


def simulate_vehicle_start(p: ClutchStartParameters, i: VehicleStartInputs) -> Result:
    """Run one vehicle start; the signals, metrics and messages of the ``vehicle-start`` experiment."""
    model, _document = build_model(p, i)
    try:
        res = model.simulate(i.duration, dt_out=DT_OUT, rtol=RTOL, atol=ATOL)
    except ModelError as err:  # e.g. chattering contact: something a person can change
        raise LabError(f"the driveline could not be simulated: {err}") from err
    t = res.t
    J1, J2 = p.engine_inertia, vehicle_inertia(p)
    flexible = i.flexible_shaft or i.with_backlash
    w1, w2 = res.w("engine"), res.w("gear_input")
    clutch_tau = -res.tau("clutch")  # torque the clutch passes to the driveline (positive = driving)
    shaft_tau = -res.tau("gear") / p.gear_ratio  # torque into the gear input (flange_a.tau of the gear)
    if flexible:
        phi_diff = -(res.phi_rel("shaft"))  # twist, positive when the engine side leads
        bh = p.backlash / 2 if i.with_backlash else 0.0
        gap = np.clip(phi_diff, -bh, bh)
        w_rel_shaft = -res.w_rel("shaft")
    else:
        phi_diff = gap = w_rel_shaft = np.zeros_like(t)
    series = [
        Series("omega_1", "rad/s", w1, "engine speed"),
        Series("omega_2", "rad/s", w2, "vehicle speed at the clutch shaft"),
        Series("alpha_2", "rad/s^2", res.a("gear_input"), "vehicle acceleration at the clutch shaft"),
        Series("jerk_2", "rad/s^3", res.jerk("gear_input"), "vehicle jerk at the clutch shaft"),
        Series("clutch_torque", "N*m", clutch_tau, "clutch torque"),
        Series("shaft_torque", "N*m", shaft_tau, "drive shaft torque (clutch side)"),
        Series("vehicle_speed", "m/s", res.w("vehicle") * p.wheel_radius, "vehicle speed"),
        Series("phi_1", "rad", res.phi("engine"), "engine angle"),
        Series("phi_2", "rad", res.phi("gear_input"), "vehicle angle at the clutch shaft"),
        Series("shaft_twist", "rad", phi_diff, "shaft twist (backlash included)"),
        Series("backlash_gap", "rad", gap, "position in the backlash gap (±b/2: contact)"),
        Series("clutch_mode", "-", res.mode("clutch"), "clutch mode (-1/1 sliding, 0 stuck, 2 free)"),
        Series("friction_energy", "J", res.energy("clutch"), "clutch friction work"),
    ]
    messages: list[str] = []
    if i.with_backlash and not i.flexible_shaft:
        messages.append("With backlash needs the elastic shaft (the backlash sits in the shaft's spring): "
                        "flexible shaft is switched on for this run.")
    ml = 0.0
    if i.road_load:
        ml = road_load_torques(p)[0] / p.gear_ratio
    constant_rigid = not flexible and i.clutch_ramp_time == 0 and not i.road_load
    if constant_rigid:
        wa1, wa2 = clutch_start_speeds(t, J1, J2, p.engine_torque, p.clutch_torque, p.engine_speed_initial,
                                       0.0, 0.0, i.clutch_engage_time)
        series += [Series("omega_1_analytic", "rad/s", wa1, "engine speed, analytical"),
                   Series("omega_2_analytic", "rad/s", wa2, "vehicle speed, analytical")]
    metrics: dict[str, Metric] = {}
    t_lock, why = _lockup(t, res.mode("clutch"), i.clutch_engage_time)
    if t_lock is None:
        base = clutch_start(J1, J2, p.engine_torque, p.clutch_torque, p.engine_speed_initial, 0.0, ml)
        if not why:
            why = base.note if base.lockup_time is None else f"the clutch did not lock within {i.duration:g} s (increase the duration)"
        metrics["lockup_time"] = Metric(None, "s", "lock-up time", note=why)
    else:
        metrics["lockup_time"] = Metric(t_lock, "s", "lock-up time",
                                        note="time from $t = 0$ (the clutch engages at the clutch engage time)")
    metrics["clutch_energy"] = Metric(float(res.energy("clutch")[-1]), "J", "clutch friction energy")
    a2 = res.a("gear_input")
    k = int(np.argmax(np.abs(a2)))
    metrics["peak_alpha_2"] = Metric(float(abs(a2[k])), "rad/s^2", "peak vehicle acceleration",
                                     note=f"$|\\alpha_2|$ is largest at $t = {t[k]:.4f}$ s")
    metrics["shunt_jerk"], metrics["shunt_acceleration"] = _shunt(t, res.jerk("gear_input"), a2, w_rel_shaft,
                                                                  res.mode("clutch"), res.events, p)
    if not flexible:
        metrics["shuffle_frequency"] = Metric(None, "Hz", "shuffle frequency",
                                              note="rigid driveline: no shaft compliance, no shuffle")
    elif t_lock is None:
        metrics["shuffle_frequency"] = Metric(None, "Hz", "shuffle frequency", note="the clutch never locked")
    else:
        f, why = _shuffle_frequency(t, w_rel_shaft, t_lock)
        metrics["shuffle_frequency"] = Metric(f, "Hz", "shuffle frequency", note=why or "from zero crossings of the shaft's relative speed after lock-up")
    eb = res.energy_balance()
    metrics["energy_balance_error"] = Metric(float(eb["relative_error"]), "-", "energy balance error",
                                             note="$|W_{engine} - E_{kin} - E_{el} - W_{diss}|\\,/\\,W_{engine}$")
    for te, what in res.events[:50]:
        messages.append(f"$t = {te:.5f}$ s: {_event_text(what)}")
    return Result(metrics=metrics, datasets=[Dataset("time", Series("time", "s", t, "time"), series)],
                  messages=messages)


def run_vehicle_start(p: ClutchStartParameters, i: VehicleStartInputs, progress: ProgressFn = no_progress) -> Result:
    result = simulate_vehicle_start(p, i)
    progress(1.0)
    return result


SWEEP_METRICS = ("lockup_time", "clutch_energy", "peak_alpha_2", "shunt_jerk", "shunt_acceleration",
                 "shuffle_frequency", "energy_balance_error")


def run_sweep(p: ClutchStartParameters, i: SweepInputs, progress: ProgressFn = no_progress) -> Result:
    base = i.model_dump(exclude={"variable", "values"})
    messages: list[str] = []
    if i.variable == "shaft_stiffness" and not (i.flexible_shaft or i.with_backlash):
        base["flexible_shaft"] = True
        messages.append("Sweeping the shaft stiffness: flexible shaft is switched on for these runs.")
    if i.variable == "backlash" and not i.with_backlash:
        base["with_backlash"] = True
        messages.append("Sweeping the backlash: With backlash is switched on for these runs.")
    datasets, rows = [], []
    unit = _SWEEP_UNITS[i.variable]
    for n, v in enumerate(i.values):
        if i.variable == "clutch_ramp_time":
            pi, ii = p, VehicleStartInputs(**{**base, "clutch_ramp_time": v})
        else:
            pi, ii = p.model_copy(update={i.variable: v}), VehicleStartInputs(**base)
        r = simulate_vehicle_start(pi, ii)
        ds = r.datasets[0]
        ds.label = f"{i.variable} = {v:g} {unit}"
        ds.meta = {"sweep_value": v, "variable": i.variable}
        datasets.append(ds)
        rows.append([v] + [r.metrics[m].value for m in SWEEP_METRICS])
        progress((n + 1) / len(i.values))
    units = [unit, "s", "J", "rad/s^2", "rad/s^3", "rad/s^2", "Hz", "-"]
    table = Table("sweep", [i.variable, *SWEEP_METRICS], units, rows)
    return Result(metrics={}, datasets=datasets, tables=[table], messages=messages)


# --------------------------------------------------------------------------------------------
# Tasks (reference answers from the same code the student runs)
# --------------------------------------------------------------------------------------------


def _baseline(p: ClutchStartParameters):
    return clutch_start(p.engine_inertia, vehicle_inertia(p), p.engine_torque, p.clutch_torque,
                        p.engine_speed_initial)


def _metric(p: ClutchStartParameters, name: str, **inputs) -> float | None:
    return simulate_vehicle_start(p, VehicleStartInputs(**inputs)).metrics[name].value


def ref_friction_energy_ramp(p: ClutchStartParameters) -> float | None:
    return _metric(p, "clutch_energy", clutch_ramp_time=p.assigned_ramp_time,
                   duration=max(3.0, p.assigned_ramp_time + 3.0))


def ref_shuffle_frequency(p: ClutchStartParameters) -> float | None:
    return _metric(p, "shuffle_frequency", flexible_shaft=True, duration=4.0)


def ref_shunt_jerk(p: ClutchStartParameters) -> float | None:
    return _metric(p, "shunt_jerk", flexible_shaft=True, with_backlash=True, lash_at_start="coast",
                   clutch_ramp_time=p.assigned_ramp_time, duration=max(3.0, p.assigned_ramp_time + 3.0))


def measure_start(built: CompiledDocument, res: RotationalResult) -> dict[str, float | None]:
    """The outputs a model answer is graded by, measured on any driveline document the same way:
    the lock-up of its (first) clutch between two bodies, the engine-side speed then, the shuffle
    frequency from its (first) shaft's relative speed after lock-up, and the shunt: the jerk of the
    body behind the shaft at a backlash contact (the jump to 2 c w_impact/J at first touch)."""
    out: dict[str, float | None] = {"lockup_time": None, "lockup_speed": None, "shuffle_frequency": None,
                                    "shunt_jerk": None}
    clutch = next((c for c in built.model.clutches if not isinstance(c.b, Fixed)), None)
    shaft = built.model.compliant[0] if built.model.compliant else None
    t = res.t
    if clutch is not None:
        t_lock, _why = _lockup(t, res.mode(clutch.name), 0.0)
        if t_lock is not None and isinstance(clutch.a, Inertia):
            out["lockup_time"] = t_lock
            out["lockup_speed"] = float(res.w(clutch.a.name)[int(np.searchsorted(t, t_lock))])
            if shaft is not None:
                out["shuffle_frequency"] = _shuffle_frequency(t, res.w_rel(shaft.name), t_lock)[0]
    if shaft is not None and isinstance(shaft.b, Inertia):
        contacts = [te for te, what in res.events if what.startswith(f"{shaft.name}:") and "-> contact" in what]
        jerk = res.jerk(shaft.b.name) if contacts else None
        peaks = [abs(float(jerk[int(np.searchsorted(t, te, side="right")) - 1])) for te in contacts]
        out["shunt_jerk"] = max(peaks) if peaks else None
    return out


def reference_startup_document(p: ClutchStartParameters) -> dict[str, object]:
    """The full start-up model of the exercise's last step: ramped clutch, elastic shaft, backlash on the
    coast flank (the shunt_jerk task's run)."""
    return vehicle_start_document(VehicleStartInputs(
        flexible_shaft=True, with_backlash=True, lash_at_start="coast", clutch_ramp_time=p.assigned_ramp_time,
        duration=max(3.0, p.assigned_ramp_time + 3.0)))


STARTUP_MODEL = ModelTask(
    parameters=model_parameters, reference=reference_startup_document, measure=measure_start,
    default_parameters=model_parameters(ClutchStartParameters()),
    checks=(OutputCheck("lockup_time", "lock-up time", "s", rtol=0.01),
            OutputCheck("lockup_speed", "engine speed at lock-up", "rad/s", rtol=0.01),
            OutputCheck("shuffle_frequency", "shuffle frequency", "Hz", rtol=0.03),
            OutputCheck("shunt_jerk", "shunt (jerk at the backlash contact)", "rad/s^3", rtol=0.05)))

TASKS = [
    Task("vehicle_inertia", "The vehicle inertia referred to the clutch shaft, $J_2 = m\\,r^2/i^2$.",
         unit="kg*m^2", rtol=0.01, reference=vehicle_inertia),
    Task("lockup_time_analytic", "Baseline (rigid, constant clutch torque from $t = 0$, no road load): the lock-up "
         "time $t_s$ from the analytical solution.", unit="s", rtol=0.01,
         reference=lambda p: _baseline(p).lockup_time),
    Task("lockup_speed", "Baseline: the common speed of engine and vehicle at lock-up.", unit="rad/s", rtol=0.01,
         reference=lambda p: _baseline(p).lockup_speed),
    Task("clutch_energy_analytic", "Baseline: the friction work in the clutch, $W = M_K\\,(\\omega_{10} - \\omega_{20})\\,t_s/2$.",
         unit="J", rtol=0.01, reference=lambda p: _baseline(p).friction_energy),
    Task("friction_energy_ramp", "Simulate a vehicle start (rigid shaft) with the clutch ramped over your assigned ramp time "
         "(clutch ramp time = assigned ramp time, engaging at $t = 0$, duration = assigned ramp time + 3 s): "
         "the clutch friction energy.",
         unit="J", rtol=0.02, reference=ref_friction_energy_ramp),
    Task("shuffle_frequency", "Flexible shaft, no backlash, clutch step at $t = 0$, duration 4 s: the shuffle "
         "frequency after lock-up (simulate, or estimate "
         "$f = \\frac{1}{2\\pi}\\sqrt{c\\,(J_1 + J_2)/(J_1 J_2)}$).",
         unit="Hz", rtol=0.03, reference=ref_shuffle_frequency),
    Task("shunt_jerk", "Flexible shaft with backlash resting on the coast flank, clutch ramped over your assigned ramp "
         "time (engaging at $t = 0$, duration = assigned ramp time + 3 s): the shunt, the peak jerk of the vehicle when "
         "the drive flanks meet.", unit="rad/s^3", rtol=0.05, reference=ref_shunt_jerk),
    Task("startup_model", "Model answer: build the full start-up model in the model editor -- engine, clutch ramped over "
         "your assigned ramp time (from $t = 0$), clutch disc $J_d$, elastic drive shaft with backlash resting on the "
         "coast flank, vehicle $J_2$ -- with your parameters (use their names, e.g. `$shaft_stiffness`), and submit "
         "it. It is graded by what it does: lock-up time, speed at lock-up, shuffle frequency and shunt, compared "
         "with the reference model's.", kind="model", model=STARTUP_MODEL),
]

# --------------------------------------------------------------------------------------------
# The lab
# --------------------------------------------------------------------------------------------

SIGNALS = [
    SignalSpec("omega_1", "rad/s", "engine speed"),
    SignalSpec("omega_2", "rad/s", "vehicle speed at the clutch shaft"),
    SignalSpec("alpha_2", "rad/s^2", "vehicle acceleration at the clutch shaft"),
    SignalSpec("jerk_2", "rad/s^3", "vehicle jerk at the clutch shaft"),
    SignalSpec("clutch_torque", "N*m", "clutch torque"),
    SignalSpec("shaft_torque", "N*m", "drive shaft torque (clutch side)"),
    SignalSpec("vehicle_speed", "m/s", "vehicle speed"),
    SignalSpec("phi_1", "rad", "engine angle"),
    SignalSpec("phi_2", "rad", "vehicle angle at the clutch shaft"),
    SignalSpec("shaft_twist", "rad", "shaft twist (backlash included)"),
    SignalSpec("backlash_gap", "rad", "position in the backlash gap (±b/2: contact)"),
    SignalSpec("clutch_mode", "-", "clutch mode (-1/1 sliding, 0 stuck, 2 free)"),
    SignalSpec("friction_energy", "J", "clutch friction work"),
    # analytical curves exist only for a rigid start with constant clutch torque (the text says so)
    SignalSpec("omega_1_analytic", "rad/s", "engine speed, analytical"),
    SignalSpec("omega_2_analytic", "rad/s", "vehicle speed, analytical"),
]
METRICS = [
    MetricSpec("lockup_time", "s", "lock-up time"),
    MetricSpec("clutch_energy", "J", "clutch friction energy"),
    MetricSpec("peak_alpha_2", "rad/s^2", "peak vehicle acceleration"),
    MetricSpec("shunt_jerk", "rad/s^3", "shunt: jerk at the backlash contact"),
    MetricSpec("shunt_acceleration", "rad/s^2", "shunt: acceleration peak at the backlash contact"),
    MetricSpec("shuffle_frequency", "Hz", "shuffle frequency"),
    MetricSpec("energy_balance_error", "-", "energy balance error"),
]
PLOTS = [
    Plot("speeds", "Engine and vehicle speed", "time",
         ["omega_1", "omega_2", "omega_1_analytic", "omega_2_analytic"]),
    Plot("torques", "Clutch and shaft torque", "time", ["clutch_torque", "shaft_torque"]),
    Plot("alpha_2", "Vehicle acceleration: shunt and shuffle", "time", ["alpha_2"]),
    Plot("jerk_2", "Vehicle jerk: the shunt at each backlash contact", "time", ["jerk_2"]),
    Plot("vehicle_speed", "Vehicle speed", "time", ["vehicle_speed"]),
]
ANIMATION = Animation(kind="driveline", dataset="time",
                      signals={"angle_engine": "phi_1", "angle_vehicle": "phi_2",
                               "omega_engine": "omega_1", "omega_vehicle": "omega_2", "shaft_twist": "shaft_twist",
                               "clutch_torque": "clutch_torque", "backlash_gap": "backlash_gap"},
                      options={"events": [{"label": "lock-up", "metric": "lockup_time"}]})

# The fewest series one vehicle start returns (some switches add signals) and its time grid give a
# lower bound of the result's size: the service refuses a run over its output limit before simulating
# it and never refuses one that would fit (event instants add a few samples; the worker still checks
# the real size).
MIN_SERIES_PER_START = 13


def output_points(p: ClutchStartParameters, i: VehicleStartInputs) -> int:
    starts = len(i.values) if isinstance(i, SweepInputs) else 1
    return starts * grid_points(i.duration, DT_OUT) * (1 + MIN_SERIES_PER_START)


LAB = Lab(
    id="clutch-start",
    title="Clutch: vehicle start, shuffle and shunt",
    summary="A friction clutch during a vehicle start: solve the two-inertia baseline by hand, compare with "
            "simulation, then add a ramped clutch, an elastic drive shaft (shuffle) and backlash (shunt).",
    version="2",  # 2: the lash rests on a flank at the start; shunt metrics at the backlash contact
    parameters=ClutchStartParameters,
    experiments=[
        Experiment("vehicle-start", "Vehicle start",
                   "Engine and vehicle coupled by the clutch; optional clutch ramp, elastic shaft, backlash, road load.",
                   VehicleStartInputs, run_vehicle_start, signals=SIGNALS, metrics=METRICS, plots=PLOTS,
                   animation=ANIMATION, duration=lambda i: i.duration, output_points=output_points),
        Experiment("sweep", "Parameter study",
                   "One vehicle start per value of clutch_ramp_time, backlash, shaft_stiffness or clutch_torque, "
                   "overlaid, with a table of the metrics.",
                   SweepInputs, run_sweep, signals=SIGNALS, metrics=[], plots=PLOTS,
                   duration=lambda i: i.duration * len(i.values), output_points=output_points),
    ],
    tasks=TASKS,
    text_file=TEXTS_DIR / "clutch-start.md",
    diagram=[
        {"id": "engine_torque", "kind": "ConstantTorque", "label": "engine torque $M_e$"},
        {"id": "engine", "kind": "Inertia", "label": "engine $J_1$"},
        {"id": "clutch", "kind": "Clutch", "label": "clutch $M_K$ (ramp command)"},
        {"id": "disc", "kind": "Inertia", "label": "clutch disc $J_d = 0.02\\,J_1$ (flexible shaft only)"},
        {"id": "shaft", "kind": "ElastoBacklash", "label": "drive shaft $c$, $d$, backlash $b$ (a spring-damper without backlash)"},
        {"id": "gear", "kind": "IdealGear", "label": "gearbox and final drive $i$"},
        {"id": "vehicle", "kind": "Inertia", "label": "vehicle $m\\,r^2$ ($J_2 = m\\,r^2/i^2$ at the clutch)"},
        {"id": "road_load", "kind": "Brake+QuadraticSpeedDependentTorque", "label": "rolling resistance and drag (optional)"},
    ],
)
