"""Every lab's animation is driven by series its experiment really returns, and a driveline shows
the lab's own speed signals (the browser no longer derives speeds from sampled angles)."""

from __future__ import annotations

import numpy as np
import pytest

import labs

ANIMATED = [(lab_id, exp.id) for lab_id, lab in labs.registry().items() if not lab_id.startswith("e2e-")
            for exp in lab.experiments if exp.animation]


def test_some_experiment_is_animated():
    assert ANIMATED


@pytest.mark.parametrize("lab_id,exp_id", [(lab, exp) for lab, exp in ANIMATED
                                           if labs.registry()[lab].experiment(exp).animation.kind == "driveline"])
def test_driveline_declares_the_speed_signals(lab_id, exp_id):
    anim = labs.registry()[lab_id].experiment(exp_id).animation
    assert {"omega_engine", "omega_vehicle"} <= set(anim.signals), anim.signals


def test_clutch_start_animation_speeds_are_the_initial_conditions():
    # at t = 0 the engine turns at its initial speed and the vehicle stands: 200 and 0 rad/s, not
    # what a difference quotient of the angles gives (199.9 and 0.065 before)
    lab = labs.registry()["clutch-start"]
    exp = lab.experiment("vehicle-start")
    params = lab.validate_parameters({})
    res = lab.run("vehicle-start", {}, {"duration": 0.5})
    ds = next(d for d in res.datasets if d.name == exp.animation.dataset)
    series = {s.name: s for s in ds.series}
    for role in exp.animation.signals.values():
        assert role in series or role == ds.x.name, role
    w1 = series[exp.animation.signals["omega_engine"]]
    w2 = series[exp.animation.signals["omega_vehicle"]]
    assert w1.unit == w2.unit == "rad/s"
    assert np.asarray(w1.values)[0] == pytest.approx(params.engine_speed_initial, abs=1e-9)
    assert np.asarray(w2.values)[0] == pytest.approx(0.0, abs=1e-9)
