"""The 'noise' design criterion: Y_L weighted by the expected torque noise and scaled to a
nominal payload (issue 13, item 7). Weights against pinocchio's RNEA, the value against an SVD
in numpy, designs, and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import mid_range_design
from excite import design
from excite.cli import main
from excite.cli.arguments import CRITERIA as CLI_CRITERIA
from excite.exceptions import InvalidValueError
from excite.excitation import CRITERIA, ExcitationObjective
from excite.excitation.weighting import FLOOR_UNLIMITED, RELATIVE_NOISE, NoiseWeighting
from excite.robot import load_robot
from excite.testing import pinocchio_inertia, to_pinocchio
from excite.trajectory import FourierTrajectory, Limits

Q0 = np.array([0.2, -0.8, 0.6, -0.4, 0.3, 0.1])


@pytest.fixture(scope="module")
def ur5e():
    return load_robot("ur5e")


@pytest.fixture(scope="module")
def planned(ur5e):
    """x of a paper-criterion design (the motion of a real design, not a random one)."""
    return design(ur5e, Q0, starts=1, rng=0, limits=Limits(collisions=False)).amplitudes.vector


def test_the_cli_offers_every_criterion():
    assert CLI_CRITERIA == CRITERIA
    assert "noise" in CRITERIA


def _check_weights_against_pinocchio(model, q0, x) -> None:
    """The 'noise' row weights of ``model`` at solver variables x: 1 / sqrt(a^2 + (b tau)^2)
    with tau from pinocchio's RNEA of the arm carrying the nominal payload."""
    pin = pytest.importorskip("pinocchio")
    objective = ExcitationObjective(model, q0, criterion="noise")
    weighting = objective.weighting
    assert weighting is not None
    pm = to_pinocchio(model)
    last = pm.njoints - 1
    pm.inertias[last] = pm.inertias[last] + pinocchio_inertia(weighting.payload)
    data = pm.createData()
    trajectory = FourierTrajectory(objective.spec, q0, objective.amplitudes(x))
    q, dq, ddq = trajectory.samples()
    tau = np.array([pin.rnea(pm, data, *s) for s in zip(q, dq, ddq, strict=True)])  # (N, n)
    sigma = np.sqrt(weighting.floor**2 + (RELATIVE_NOISE * tau) ** 2)
    np.testing.assert_allclose(objective.weights(x), (1.0 / sigma).ravel(), rtol=1e-9)
    # and a batch scored in one compiled call: f of numpy's SVD of that weighted Y_L
    y = objective.regressor(x) * (1.0 / sigma).ravel()[:, None] * weighting.scale
    sv = np.linalg.svd(y, compute_uv=False)
    values = objective.values(np.stack([x, 0.5 * x]))
    assert values[0] == objective.value(x)
    assert values[0] == pytest.approx(-2.0 * np.sum(np.log(sv)), rel=1e-8)


def test_weights_are_one_over_the_expected_noise_of_pinocchios_torques(ur5e, planned):
    _check_weights_against_pinocchio(ur5e, Q0, planned)
    # the wrist's samples weigh far more than the shoulder's (the reason for the criterion)
    w = ExcitationObjective(ur5e, Q0, criterion="noise").weights(planned).reshape(-1, 6)
    assert np.median(w[:, 5]) > 20 * np.median(w[:, 1])


@pytest.mark.parametrize("name", ["ur5e", "puma560"])
def test_weights_match_pinocchio_on_every_builtin_robot(name):
    model = load_robot(name)  # puma560: no effort limits, no rated payload
    _check_weights_against_pinocchio(model, *mid_range_design(model, 3))


def test_weights_match_pinocchio_on_urdf_arms(arm):
    model = arm.load()
    _check_weights_against_pinocchio(model, *mid_range_design(model, 4))


def test_value_is_minus_log_det_of_the_weighted_scaled_regressor(ur5e, planned):
    objective = ExcitationObjective(ur5e, Q0, criterion="noise")
    y = objective.regressor(planned) * objective.weights(planned)[:, None]
    scaled = y * objective.weighting.scale
    expected = -2.0 * np.sum(np.log(np.linalg.svd(scaled, compute_uv=False)))
    assert objective.value(planned) == pytest.approx(expected, rel=1e-10)
    assert objective.report(planned).f == pytest.approx(expected, rel=1e-12)
    assert objective.values(np.stack([planned, 0.5 * planned]))[0] == objective.value(planned)
    # not the unweighted criterion under another name
    plain = ExcitationObjective(ur5e, Q0, criterion="logdet")
    assert abs(plain.value(planned) - expected) > 1.0


@pytest.mark.parametrize("per_joint", [False, True], ids=["shared", "per_joint"])
def test_a_batch_is_scored_in_one_call_as_each_alone(ur5e, planned, per_joint):
    """values() of a batch (one compiled call, the Gram's eigenvalues or, for a poorly excited
    row, the accurate singular values) equals value() of each row bitwise, and numpy's SVD of
    the weighted, scaled Y_L to 1e-10."""
    objective = ExcitationObjective(ur5e, Q0, per_joint=per_joint, criterion="noise")
    rng = np.random.default_rng(3)
    x = planned if not per_joint else np.repeat(planned.reshape(2, -1), 6, axis=0).ravel()
    batch = np.stack([x, 0.9 * x, x + 0.02 * rng.standard_normal(x.size), 0.1 * x])
    values = objective.values(batch)
    assert [objective.value(row) for row in batch] == values.tolist()
    for row, value in zip(batch, values, strict=True):
        y = objective.regressor(row) * objective.weights(row)[:, None] * objective.weighting.scale
        sv = np.linalg.svd(y, compute_uv=False)
        assert value == pytest.approx(-2.0 * np.sum(np.log(sv)), rel=1e-10)
    lam, accurate = objective._eigenvalues(batch)
    assert accurate.tolist() == [False, False, False, True]  # the last row: the accurate route
    assert lam[-1, -1] < 1e-7 * lam[-1, 0] < lam[0, -1]


def test_nominal_payload_and_floor_follow_the_robot(ur5e):
    weighting = NoiseWeighting.for_model(ur5e)
    assert weighting.payload[9] == pytest.approx(0.5 * ur5e.rated_payload)
    np.testing.assert_allclose(weighting.floor, RELATIVE_NOISE * 1e-3 * ur5e.tau_max)
    assert np.all(weighting.scale > 0) and weighting.scale[9] == weighting.payload[9]
    unlimited = NoiseWeighting.for_model(load_robot("puma560"))  # no effort limits, no rating
    np.testing.assert_allclose(unlimited.floor, RELATIVE_NOISE * FLOOR_UNLIMITED)
    assert unlimited.payload[9] == 1.0


def test_noise_design_improves_its_criterion_over_the_paper_design(ur5e):
    limits = Limits(collisions=False)
    paper = design(ur5e, Q0, starts=2, rng=4, limits=limits)
    noise = design(ur5e, Q0, starts=2, rng=4, limits=limits, criterion="noise")
    assert noise.status == "ok" and noise.check.ok
    objective = ExcitationObjective(ur5e, Q0, criterion="noise")
    assert noise.f == pytest.approx(objective.report(noise.amplitudes.vector).f, rel=1e-12)
    assert noise.f < objective.value(paper.amplitudes.vector) - 0.01


def test_a_prior_adds_to_the_weighted_information_with_its_gradient(ur5e, planned):
    """With the information of runs made (in the weighted units), f is -log det of the weighted,
    scaled Gram plus the scaled prior; its gradient matches central differences."""
    objective = ExcitationObjective(ur5e, Q0, criterion="noise")
    y = objective.regressor(planned) * objective.weights(planned)[:, None]
    rng = np.random.default_rng(4)
    root = rng.standard_normal((10, 10)) * 0.3
    prior = (y.T @ y) * 0.2 + root @ root.T * np.abs(y.T @ y).max() * 1e-6
    combined = objective.with_prior(prior)
    scale = objective.weighting.scale
    expected = -np.linalg.slogdet(scale[:, None] * (y.T @ y + prior) * scale)[1]
    assert combined.value(planned) == pytest.approx(expected, rel=1e-9)
    assert combined.value(planned) < objective.value(planned)  # more information
    f, grad = combined.value_and_grad(planned)
    assert f == pytest.approx(expected, rel=1e-9)
    step = 1e-6
    numeric = [
        (combined.value(planned + step * e) - combined.value(planned - step * e)) / (2 * step)
        for e in np.eye(planned.size)
    ]
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-6 * np.abs(grad).max())
    with pytest.raises(InvalidValueError, match="symmetric"):
        objective.with_prior(prior + np.triu(np.ones((10, 10)), 1))


def test_cli_design_with_the_noise_criterion(capsys):
    q0 = ",".join(str(v) for v in Q0)
    args = ["design", "--q0", q0, "--starts", "1", "--no-collisions", "--criterion", "noise"]
    assert main([*args, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "ok" and np.isfinite(out["f"])
