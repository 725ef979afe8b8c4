"""AWD-lab benchmarks: medians of repeats, with a baseline measured in the same run.

Bars (issue 9, 22): the full 1080 s cycle <= 1 s wall on one core, the split-friction corner
alone <= 0.2 s when it starts from a kept cycle run's state (issue 22: the corner starts from the
cycle's own state at its window; without a kept run it integrates the cycle up to there, also
timed), and the same manoeuvre side by side with the CommonRoad multi-body model (PyPI
``commonroad-vehicle-models``, integrated with scipy's odeint as its README does) as a ratio of
real-time factors.
Baseline: 10^5 iterations of a scalar Python loop (the interpreter's speed on this machine).
Compile: the right-hand side, Jacobian and tyre are numba kernels cached on disk
(:mod:`models.jit`). The one-off compile is measured in a fresh process with an empty
NUMBA_CACHE_DIR (import + first corner minus a warm corner), and the cached start in a second fresh
process on that cache; the timed runs below run on compiled code.
CommonRoad lives in its own virtualenv (it is no project dependency): set
VDLAB_CR_PYTHON to its interpreter (default /tmp/crvenv/bin/python); without it that row is skipped.
Run: .venv/bin/python benchmarks/bench_awd.py [cycle_repeats] [corner_repeats]
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import labs.awd_coupling as A
from models.cycles import builtin_cycle

CYCLE_REPEATS = int(sys.argv[1]) if len(sys.argv) > 1 else 3
CORNER_REPEATS = int(sys.argv[2]) if len(sys.argv) > 2 else 5
CR_PYTHON = os.environ.get("VDLAB_CR_PYTHON", "/tmp/crvenv/bin/python")
P = A.AwdParameters()


def timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - t0, time.process_time() - c0, out


def repeat(fn, n):
    runs = [timed(fn) for _ in range(n)]
    return runs[0], statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs), runs[-1][2]


def baseline() -> None:
    x = 0.0
    for k in range(100_000):
        x += k * 1e-9


def cycle(mode: str):
    return A._simulate(P, mode, builtin_cycle("urban-1080"), "cycle", A.no_progress)


_STARTS: dict[str, object] = {}


def corner(mode: str):
    """The corner from the cycle's state at its window (as the lab does after a cycle run)."""
    if mode not in _STARTS:
        car, ref, route, res = cycle(mode)
        _STARTS[mode] = res.segment_state(A.corner_window(ref, route, A.shift_times(P, ref))[0])
    return A._simulate(P, mode, builtin_cycle("urban-1080"), "corner", A.no_progress, start=_STARTS[mode])


def corner_from_scratch(mode: str):
    """The corner with no kept cycle run: it integrates the cycle up to the window first."""
    return A._simulate(P, mode, builtin_cycle("urban-1080"), "corner", A.no_progress)


CR_SCRIPT = r"""
import json, sys, time
import numpy as np
from scipy.integrate import odeint
from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
from vehiclemodels.init_mb import init_mb
from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb
d = json.load(sys.stdin)
t = np.asarray(d["t"]); delta = np.asarray(d["delta"]); ax = np.asarray(d["ax"])
p = parameters_vehicle2()
p.steering.v_max, p.steering.v_min = 10.0, -10.0  # no steering-rate clamp (the replayed trace is the input)
ddelta = np.gradient(delta, t)
x0 = init_mb([0.0, 0.0, delta[0], max(d["v0"], 0.2), 0.0, 0.0, 0.0], p)
def rhs(x, tt):
    k = min(int(np.searchsorted(t, tt)), len(t) - 1)
    return vehicle_dynamics_mb(x, [ddelta[k], ax[k]], p)
ts = []
for _ in range(d["repeats"]):
    t0 = time.perf_counter()
    sol = odeint(rhs, x0, t - t[0], rtol=1e-5, atol=1e-7)
    ts.append(time.perf_counter() - t0)
print(json.dumps({"median": float(np.median(ts)), "final_speed": float(sol[-1, 3])}))
"""


def commonroad_row(res) -> str:
    if not os.path.exists(CR_PYTHON):
        return f"CommonRoad MB: skipped (no interpreter at {CR_PYTHON}; install commonroad-vehicle-models there)"
    o = res.outputs
    step = max(1, int(round(0.05 / (res.t[1] - res.t[0]))))
    payload = {"t": res.t[::step].tolist(), "delta": o["delta"][::step].tolist(), "ax": o["ax"][::step].tolist(),
               "v0": float(res.state("vx")[0]), "repeats": 3}
    proc = subprocess.run([CR_PYTHON, "-c", CR_SCRIPT], input=json.dumps(payload), capture_output=True, text=True,
                          timeout=1200)
    if proc.returncode != 0:
        return "CommonRoad MB: failed: " + proc.stderr.strip().splitlines()[-1]
    cr = json.loads(proc.stdout)
    return cr


COMPILE_SCRIPT = r"""
import json, time
t0 = time.perf_counter()
import labs.awd_coupling as A
from models.cycles import builtin_cycle
t1 = time.perf_counter()
A._simulate(A.AwdParameters(), "on-demand", builtin_cycle("urban-1080"), "corner", A.no_progress)
t2 = time.perf_counter()
A._simulate(A.AwdParameters(), "on-demand", builtin_cycle("urban-1080"), "corner", A.no_progress)
t3 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "first_corner": t2 - t1, "warm_corner": t3 - t2}))
"""


def compile_rows() -> None:
    """A cold process (empty numba cache: it compiles) and a second one on that cache (it loads)."""
    with tempfile.TemporaryDirectory(prefix="vdlab-numba-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("cold (compiles, empty cache)", "cached (second process)"):
            proc = subprocess.run([sys.executable, "-c", COMPILE_SCRIPT], env=env, capture_output=True, text=True,
                                  timeout=900, cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
            if proc.returncode != 0:
                print(f"compile {label}: failed: {proc.stderr.strip().splitlines()[-1]}")
                continue
            d = json.loads(proc.stdout)
            print(f"start {label:30s}: import {d['import']:.2f} s, first corner {d['first_corner']:.2f} s, "
                  f"warm corner {d['warm_corner']:.3f} s -> compile/load {d['first_corner'] - d['warm_corner']:.2f} s")


def reference_rows(base: float, students: int = 3) -> None:
    """What a student's first opening of an assignment costs: backend.params.draw (called by
    get_or_create_parameter_set) generates the values and computes the reference answers (three
    cycles and two corners, each student's car being different)."""
    from types import SimpleNamespace

    import labs
    from backend import params

    lab = labs.get_lab("awd-coupling")
    assignment = SimpleNamespace(id=1, parameter_overrides={})
    runs = [timed(lambda: params.draw(lab, "bench-secret", assignment, sid, 0)) for sid in range(1, students + 1)]
    wall = statistics.median(r[0] for r in runs)
    cpu = statistics.median(r[1] for r in runs)
    print(f"{'one student parameter set (values + reference answers)':44s} {'':8s} {wall:9.2f} {cpu:7.2f} "
          f"{wall / base:8.0f}   (median of {students} students; a class of 30: ~{30 * cpu:.0f} s CPU)")


def main() -> None:
    load = os.getloadavg()
    print(f"cores {os.cpu_count()}, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} (at start)")
    compile_rows()
    corner("on-demand")  # this process's own first call loads the compiled kernels
    base = statistics.median(timed(baseline)[0] for _ in range(9))
    print(f"baseline (1e5-iteration Python loop): {base * 1e3:.2f} ms")
    print(f"{'case':44s} {'first s':>8s} {'median s':>9s} {'cpu s':>7s} {'x base':>8s} {'RTF':>8s} {'rhs':>7s} {'jac':>6s}")
    print("(median s: wall; cpu s: CPU median; x base: wall median / baseline; RTF: simulated / wall)")
    for mode in ("off", "on-demand", "locked"):
        first, med, cpu, out = repeat(lambda: cycle(mode), CYCLE_REPEATS)
        res = out[3]
        sim_time = res.t[-1] - res.t[0]
        print(f"{'urban-1080 cycle (1080 s), ' + mode:44s} {first[0]:8.2f} {med:9.2f} {cpu:7.2f} {med / base:8.0f} "
              f"{sim_time / med:8.0f} {res.rhs_calls:7d} {res.jac_calls:6d}")
    first, med, cpu, out = repeat(lambda: corner("on-demand"), CORNER_REPEATS)
    res = out[3]
    sim_time = res.t[-1] - res.t[0]
    ours_rtf = sim_time / med
    print(f"{'split-mu corner alone (%.0f s), on-demand' % sim_time:44s} {first[0]:8.2f} {med:9.3f} {cpu:7.3f} "
          f"{med / base:8.0f} {ours_rtf:8.0f} {res.rhs_calls:7d} {res.jac_calls:6d}")
    first2, med2, cpu2, out2 = repeat(lambda: corner_from_scratch("on-demand"), max(1, CORNER_REPEATS // 2))
    print(f"{'split-mu corner, no kept cycle run (prefix)':44s} {first2[0]:8.2f} {med2:9.3f} {cpu2:7.3f} "
          f"{med2 / base:8.0f} {sim_time / med2:8.0f} {out2[3].rhs_calls:7d} {out2[3].jac_calls:6d}")
    cr = commonroad_row(res)
    if isinstance(cr, str):
        print(cr)
    else:
        cr_rtf = sim_time / cr["median"]
        print(f"{'CommonRoad MB, same steering + ax replayed':44s} {'':8s} {cr['median']:9.3f} {'':7s} "
              f"{cr['median'] / base:8.0f} {cr_rtf:8.1f}")
        print(f"real-time factor ratio (this model / CommonRoad MB) on the corner: {ours_rtf / cr_rtf:.2f}")
    reference_rows(base)
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} (at end)")


if __name__ == "__main__":
    main()
