"""The 'friction' design criterion: criterion 'noise' for an estimate that identifies joint
friction too (issue 13). Its value against the inverse of the full information's covariance
block, a batch against each row alone, a joint at rest, a prior, designs (what they lose to
--friction, by Cramer-Rao) and the CLI. The gradient is in test_objective.py."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import friction_blocks, marginal_information, mid_range_design
from excite import design
from excite.cli import main
from excite.excitation import ExcitationObjective
from excite.robot import load_robot
from excite.trajectory import Limits

Q0 = np.array([0.2, -0.8, 0.6, -0.4, 0.3, 0.1])
LIMITS = Limits(collisions=False)


@pytest.fixture(scope="module")
def ur5e():
    return load_robot("ur5e")


@pytest.fixture(scope="module")
def planned(ur5e):
    """x of a per-joint 'noise' design (the motion of a real design, not a random one)."""
    result = design(ur5e, Q0, starts=1, rng=0, limits=LIMITS, per_joint=True, criterion="noise")
    return result.amplitudes.vector


def expected_value(objective: ExcitationObjective, x: np.ndarray) -> float:
    return -np.linalg.slogdet(marginal_information(*friction_blocks(objective, x)))[1]


def test_value_is_minus_log_det_of_phis_marginal_information(ur5e, planned):
    objective = ExcitationObjective(ur5e, Q0, per_joint=True, criterion="friction")
    expected = expected_value(objective, planned)
    assert objective.value(planned) == pytest.approx(expected, rel=1e-9)
    assert objective.report(planned).f == pytest.approx(expected, rel=1e-9)
    assert objective.value_and_grad(planned)[0] == pytest.approx(expected, rel=1e-9)
    # less than criterion 'noise''s information (friction takes some), not the same
    noise = ExcitationObjective(ur5e, Q0, per_joint=True, criterion="noise")
    assert objective.value(planned) > noise.value(planned) + 0.1


def _check_batch(model, q0: np.ndarray, x: np.ndarray) -> np.ndarray:
    """values() of a batch (one compiled call) equals value() of each row bitwise, and the
    marginal information's value to 1e-8, with a poorly excited row (0.05 x) among them;
    returns which rows took the accurate (QR) route."""
    objective = ExcitationObjective(model, q0, per_joint=True, criterion="friction")
    rng = np.random.default_rng(5)
    noisy = x + 0.01 * rng.standard_normal(x.size) * np.abs(x).max()
    batch = np.stack([x, 0.8 * x, noisy, 0.05 * x])
    values = objective.values(batch)
    assert [objective.value(row) for row in batch] == values.tolist()
    for row, value in zip(batch, values, strict=True):
        assert value == pytest.approx(expected_value(objective, row), rel=1e-8)
        assert value == pytest.approx(objective.report(row).f, rel=1e-10)  # SVD of P Y
    return objective._eigenvalues(batch)[1]


def test_a_batch_is_scored_in_one_call_as_each_alone(ur5e, planned):
    accurate = _check_batch(ur5e, Q0, planned)
    assert accurate.tolist() == [False, False, False, True]  # the last: the accurate route


@pytest.mark.parametrize("name", ["ur5e", "puma560"])
def test_a_batch_on_every_builtin_robot(name):
    model = load_robot(name)
    _check_batch(model, *mid_range_design(model, 3, per_joint=True))


def test_a_batch_on_urdf_arms(arm):
    model = arm.load()
    _check_batch(model, *mid_range_design(model, 4, per_joint=True))


def test_a_joint_at_rest_has_no_friction_to_take_out(ur5e, planned):
    """A joint that does not move has no friction columns: its rows count as for 'noise', in
    the compiled batch and in numpy alike."""
    objective = ExcitationObjective(ur5e, Q0, per_joint=True, criterion="friction")
    x = planned.copy()
    k = objective.spec.n_harmonics
    for offset in (0, 6 * k):  # A and B of joint 6
        x[offset + 5 * k : offset + 6 * k] = 0.0
    velocity = objective._states(x)[1]
    assert np.abs(velocity[5]).max() == 0.0
    expected = expected_value(objective, x)
    assert objective.value(x) == pytest.approx(expected, rel=1e-8)
    assert objective.report(x).f == pytest.approx(expected, rel=1e-8)
    assert np.all(np.isfinite(objective.value_and_grad(x)[1]))


def test_the_friction_columns_gram_inverses_are_the_pseudo_inverses():
    """FrictionColumns.at's 2 x 2 pseudo-inverses in closed form against numpy's pinv: a moving
    joint (full rank), one at rest (no columns), one whose two columns are parallel (|dq| the
    same at every sample: rank 1); and the columns and their slopes themselves."""
    from excite.excitation.friction import SMOOTHING, FrictionColumns

    rng = np.random.default_rng(3)
    dq = rng.normal(0.0, 0.5, (4, 100))
    dq[1] = 0.0
    dq[2] = 0.3 * np.sign(rng.normal(size=100))
    w = rng.uniform(0.5, 2.0, (4, 100))
    w[2] = 1.0
    columns = FrictionColumns.at(w, dq)
    coulomb = np.tanh(dq / SMOOTHING)
    np.testing.assert_allclose(columns.a, w[:, :, None] * np.stack([dq, coulomb], 2), rtol=1e-14)
    np.testing.assert_allclose(columns.slope[..., 1], (1 - coulomb**2) / SMOOTHING, atol=1e-12)
    gram = np.einsum("itk,itl->ikl", columns.a, columns.a)
    expected = np.linalg.pinv(gram, rcond=1e-10)
    np.testing.assert_allclose(columns.c, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
    assert np.all(columns.c[1] == 0.0)
    assert np.linalg.matrix_rank(columns.c[2]) == 1


def test_a_prior_adds_to_the_marginal_information_with_its_gradient(ur5e, planned):
    objective = ExcitationObjective(ur5e, Q0, per_joint=True, criterion="friction")
    y, friction = friction_blocks(objective, planned)
    information = marginal_information(y, friction)
    scale = objective.weighting.scale
    prior = 0.3 * information / np.outer(scale, scale)  # in the weighted, unscaled units
    combined = objective.with_prior(prior)
    expected = -np.linalg.slogdet(information * 1.3)[1]
    f, grad = combined.value_and_grad(planned)
    assert f == pytest.approx(expected, rel=1e-8)
    assert combined.value(planned) == pytest.approx(expected, rel=1e-8)
    rng = np.random.default_rng(2)
    for direction in rng.standard_normal((3, planned.size)):

        def central(step: float, direction: np.ndarray = direction) -> float:
            ahead = combined.value(planned + step * direction)
            return (ahead - combined.value(planned - step * direction)) / (2 * step)

        # Richardson: tanh(dq / 0.05) curves f sharply, and f's last bits (an ill-conditioned
        # information) are noise to a step small enough to make the plain difference exact.
        numeric = (4 * central(5e-6) - central(1e-5)) / 3
        assert grad @ direction == pytest.approx(numeric, rel=1e-5)


def cramer_rao_loss(model, q0: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Per phi entry, the Cramer-Rao standard deviation with friction estimated over the one
    without (the noise model of criterion 'noise')."""
    objective = ExcitationObjective(model, q0, per_joint=True, criterion="noise")
    y, friction = friction_blocks(objective, x)
    with_friction = np.diag(np.linalg.inv(marginal_information(y, friction)))
    return np.sqrt(with_friction / np.diag(np.linalg.inv(y.T @ y)))


def test_a_friction_design_loses_less_to_estimating_friction(ur5e):
    """What the criterion is for: designed for it, phi's standard deviations grow less when
    friction is estimated with it than for a 'noise' design (the worst entry). Four starts: at
    two, which local optimum a design lands in turns on the solver's last bits (one of these
    friction designs fell into a poorer one when the SLSQP driver changed)."""
    for q0 in (Q0, np.array([-0.3, -1.2, 1.1, -0.9, -0.4, 0.5])):
        losses = {}
        for criterion in ("noise", "friction"):
            result = design(
                ur5e, q0, starts=4, rng=1, limits=LIMITS, per_joint=True, criterion=criterion
            )
            assert result.status == "ok" and result.check.ok
            losses[criterion] = cramer_rao_loss(ur5e, q0, result.amplitudes.vector)
        assert losses["friction"].max() < 0.8 * losses["noise"].max()
        assert np.median(losses["friction"]) < 1.3


def test_cli_design_with_the_friction_criterion(capsys):
    q0 = ",".join(str(v) for v in Q0)
    code = main(
        ["design", "--q0", q0, "--starts", "1", "--per-joint", "--criterion", "friction",
         "--no-collisions", "--json"]
    )  # fmt: skip
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "ok" and np.isfinite(out["f"]) and out["f"] < 0
