"""Closed loop on the nonlinear plant from the paper's start (SPEC 7, Figs. 3 and 5)."""
import math

import numpy as np
import pytest

from quad_mpc_ros.core.episode import (
    PAPER_START, DivergenceBounds, hover_state, run_episode,
)
from quad_mpc_ros.core.params import QuadParams
from quad_mpc_ros.core.weights import PAPER_LEARNED, TRIAL_AND_ERROR


@pytest.fixture(scope="module")
def learned():
    return run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r)


@pytest.fixture(scope="module")
def trial():
    return run_episode(TRIAL_AND_ERROR.q, TRIAL_AND_ERROR.r)


def test_learned_weights_reach_target(learned):
    assert not learned.diverged
    assert learned.states.shape == (151, 12) and learned.inputs.shape == (150, 4)
    assert learned.perturbations.shape == (150, 30, 4)
    assert learned.final_position_error < 0.5
    assert np.abs(learned.states[:, 3:6]).max() <= 0.35


def test_trial_and_error_weights_converge(trial):
    # eq. 21 weights converge much more slowly (q_z = 0.1, heavy velocity weights): after 15 s
    # the error is down from 9.6 m to about 0.6 m, below 0.5 m at about 17 s.
    assert not trial.diverged
    e0 = np.linalg.norm(PAPER_START)
    assert trial.final_position_error < 0.1 * e0
    assert np.all(np.diff(trial.tracking_error[20:]) < 0)  # monotone approach after take-off
    longer = run_episode(TRIAL_AND_ERROR.q, TRIAL_AND_ERROR.r, steps=250)
    assert longer.final_position_error < 0.5


def test_learned_beats_trial_and_error_fig5(learned, trial):
    assert learned.cost < trial.cost
    assert learned.accumulated_error[-1] == pytest.approx(learned.cost)


def test_cost_is_eq14_recomputed_from_states(learned):
    e = np.linalg.norm(learned.states[1:, 0:3] - learned.targets[1:, 0:3], axis=1)
    np.testing.assert_allclose(learned.tracking_error, e)
    assert learned.cost == pytest.approx(float(np.sum(e**2)), rel=1e-12)


def test_perturbations_converge_to_zero_fig6(learned):
    g0 = np.abs(learned.perturbations[:, 0, :]).max(axis=1)
    assert g0[-10:].max() < 0.05 * g0[:10].max()


def test_u1_within_limits_and_inputs_finite(learned):
    assert np.all(np.isfinite(learned.inputs))
    assert learned.inputs[:, 0].min() >= 0.0 and learned.inputs[:, 0].max() <= 40.0


def test_divergence_ends_early_with_penalty():
    # the plant is four times heavier than the controller's model: 40 N cannot hold it up
    heavy = QuadParams(m=4 * 1.79)
    res = run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r, plant_params=heavy)
    bounds = DivergenceBounds()
    assert res.diverged
    assert len(res.tracking_error) < 150
    assert res.cost == bounds.penalty(150) and math.isfinite(res.cost)
    assert res.cost > run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r).cost


def test_flip_is_divergence():
    x0 = hover_state((0.0, 0.0, 0.0))
    x0[3] = 2.0  # rolled past 90 degrees
    res = run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r, x0=x0, steps=10)
    assert res.diverged and res.steps == 10 and math.isfinite(res.cost)


def test_moving_target_and_disturbance_hooks():
    wind = np.array([0.5, 0.0, 0.0])
    res = run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r, x0=hover_state((0, 0, 0)),
                      target=lambda t: np.array([0.1 * t, 0.0, 0.0]), steps=50,
                      disturbance=lambda t: wind)
    assert not res.diverged
    np.testing.assert_allclose(res.targets[-1, 0], 0.1 * 5.0)
    assert res.states[-1, 0] > 0.2  # it follows the target


def test_bad_arguments():
    with pytest.raises(ValueError, match="steps"):
        run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r, steps=0)
    with pytest.raises(ValueError, match="x0"):
        run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r, x0=np.full(12, np.nan))
    with pytest.raises(ValueError, match="target"):
        run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r, target=[0, 0])
    with pytest.raises(ValueError, match="q must"):
        run_episode(-PAPER_LEARNED.q, PAPER_LEARNED.r)
