"""Clutch lab timings: medians over repeats, and ratios against the rigid baseline of the same run.

Run: .venv/bin/python benchmarks/bench_clutch.py [repeats]
"model" rows time the driveline simulation alone (models.rotational.Model.simulate); "lab" rows the
whole experiment (model + signals + metrics). Bars from issue 3: vehicle start with backlash, model
alone, median <= 20 ms; a 10-value sweep <= 0.2 s.
"""

from __future__ import annotations

import statistics
import sys
import time

from labs.clutch_start import ATOL, DT_OUT, LAB, RTOL, VehicleStartInputs, build_model


def median_time(fn, repeats: int) -> float:
    fn()  # warm up (imports, caches)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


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
        med = median_time(fn, repeats)
        base = base or med
        rows.append((name, med, med / base))
    width = max(len(r[0]) for r in rows)
    print(f"{'case':<{width}}  {'median ms':>10}  {'x baseline':>10}   (repeats={repeats})")
    for name, med, ratio in rows:
        print(f"{name:<{width}}  {med * 1e3:10.2f}  {ratio:10.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 21)
