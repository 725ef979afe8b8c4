"""Clutch lab timings: medians over repeats, and ratios against the rigid baseline of the same run.

Run: .venv/bin/python benchmarks/bench_clutch.py [repeats]
"model" rows time the driveline simulation alone (models.rotational.Model.simulate); "lab" rows the
whole experiment (model + signals + metrics). "cpu ms" is the median CPU time of this process, which
other processes on a loaded machine disturb less than the wall clock; the load average is printed. Bars from issue 3: vehicle start with backlash, model
alone, median <= 20 ms; a 10-value sweep <= 0.2 s.
"""

from __future__ import annotations

import os
import statistics
import sys
import time

from labs.clutch_start import ATOL, DT_OUT, LAB, RTOL, VehicleStartInputs, build_model


def median_time(fn, repeats: int) -> tuple[float, float]:
    """Median wall-clock time (the bar) and median CPU time of this process (steadier on a busy machine)."""
    fn()  # warm up (imports, caches)
    times, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(times), statistics.median(cpu)


def model_only(inputs: dict):
    p = LAB.validate_parameters(LAB.default_parameters())
    i = VehicleStartInputs(**inputs)

    def run():
        model, _ = build_model(p, i)
        return model.simulate(i.duration, dt_out=DT_OUT, rtol=RTOL, atol=ATOL)

    return run


def main(repeats: int = 21) -> None:
    p = LAB.default_parameters()
    backlash = {"flexible_shaft": True, "with_backlash": True}
    cases = [
        ("model: vehicle-start rigid (baseline)", model_only({})),
        ("model: vehicle-start flexible + backlash", model_only(backlash)),
        ("model: vehicle-start flexible + backlash, ramp 0.5 s", model_only({**backlash, "clutch_ramp_time": 0.5})),
        ("lab: vehicle-start rigid", lambda: LAB.run("vehicle-start", p, {})),
        ("lab: vehicle-start flexible + backlash", lambda: LAB.run("vehicle-start", p, backlash)),
        ("lab: sweep 10 x clutch_ramp_time (rigid)",
         lambda: LAB.run("sweep", p, {"variable": "clutch_ramp_time", "values": [0.1 * k for k in range(10)]})),
        ("lab: sweep 10 x backlash (flexible)",
         lambda: LAB.run("sweep", p, {"variable": "backlash", "values": [0.01 * (k + 1) for k in range(10)]})),
    ]
    rows = []
    base = None
    for name, fn in cases:
        med, cpu = median_time(fn, repeats)
        base = base or med
        rows.append((name, med, med / base, cpu))
    width = max(len(r[0]) for r in rows)
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"{'case':<{width}}  {'median ms':>10}  {'x baseline':>10}  {'cpu ms':>8}   (repeats={repeats}, load {load})")
    for name, med, ratio, cpu in rows:
        print(f"{name:<{width}}  {med * 1e3:10.2f}  {ratio:10.2f}  {cpu * 1e3:8.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 21)
