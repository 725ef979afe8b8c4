"""Issue 8.3 across the labs: every experiment declares its output size (so an oversized run is a 422
before it is simulated), and the inputs a 422 names are inputs the experiment has."""

from __future__ import annotations

import pytest

import labs

EXPERIMENTS = [(lab.id, e) for lab in labs.registry().values() for e in lab.experiments]


@pytest.mark.parametrize(("lab_id", "experiment"), EXPERIMENTS, ids=[f"{lab}/{e.id}" for lab, e in EXPERIMENTS])
def test_every_experiment_declares_its_output_size(lab_id, experiment):
    assert experiment.output_points is not None, f"{lab_id}/{experiment.id} does not declare output_points"
    lab = labs.get_lab(lab_id)
    n = experiment.expected_points(lab.validate_parameters({}), experiment.inputs())
    assert isinstance(n, int) and n >= 0


@pytest.mark.parametrize(("lab_id", "experiment"), EXPERIMENTS, ids=[f"{lab}/{e.id}" for lab, e in EXPERIMENTS])
def test_the_inputs_named_for_the_output_size_exist(lab_id, experiment):
    unknown = set(experiment.output_inputs) - set(experiment.inputs.model_fields)
    assert not unknown, f"{lab_id}/{experiment.id}: output_inputs {sorted(unknown)} are not inputs"
