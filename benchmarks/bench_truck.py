"""Truck braking benchmarks: medians of 21 repeats, with a baseline measured in the same run.

Bars (issue 5): brake-design check for both load states <= 20 ms; a 60 km/h stop <= 0.3 s.
Baseline: 10^5 iterations of a scalar Python loop (the interpreter's speed on this machine), so the
ratios compare across machines.
Run: .venv/bin/python benchmarks/bench_truck.py
"""

from __future__ import annotations

import statistics
import time

from labs.truck_braking import LAB, BrakeDesignInputs, StraightBrakingInputs, compliance, simulate_straight

REPEATS = 21


def median_time(fn, repeats: int = REPEATS) -> float:
    fn()  # warm up
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def baseline() -> None:
    x = 0.0
    for k in range(100_000):
        x += k * 1e-9


def main() -> None:
    p = LAB.validate_parameters(LAB.default_parameters())
    design = BrakeDesignInputs(valve="proportional", rear_ratio_unladen=0.5)
    stop = StraightBrakingInputs(**design.model_dump(exclude={"valve", "rear_ratio_unladen"}), valve="proportional",
                                 rear_ratio_unladen=0.5, load_state="laden", initial_speed=60.0, demand_pressure=7.0)
    stop_unladen_lock = StraightBrakingInputs(load_state="unladen", initial_speed=60.0, demand_pressure=3.0)
    t_base = median_time(baseline)
    rows = [
        ("baseline: 1e5 scalar loop iterations", t_base, None),
        ("brake-design check, both load states", median_time(lambda: compliance(p, design)), 0.020),
        ("straight braking 60 km/h, laden, no lock", median_time(lambda: simulate_straight(p, stop)), 0.300),
        ("straight braking 60 km/h, unladen, rear lock", median_time(lambda: simulate_straight(p, stop_unladen_lock)), 0.300),
        ("brake-design experiment (result incl. curves)", median_time(lambda: LAB.run("brake-design", p.model_dump(), design.model_dump())), None),
    ]
    print(f"{'case':50s} {'median':>10s} {'bar':>8s} {'ratio':>8s}  ok")
    for name, t, bar in rows:
        ratio = t / t_base
        ok = "" if bar is None else ("yes" if t <= bar else "NO")
        print(f"{name:50s} {t * 1e3:8.2f}ms {'' if bar is None else f'{bar * 1e3:.0f}ms':>8s} {ratio:8.2f}  {ok}")


if __name__ == "__main__":
    main()
