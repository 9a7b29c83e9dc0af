# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""core.control.condensed's closed-form feasibility test (:class:`ReachTest`): it never passes a
closed form that breaks a bound of eq. 12 (checked row by row against the full maps), it
passes the usual step near the target, and a tracking step that takes it answers exactly as
the row-by-row check does."""
import dataclasses

import numpy as np
import pytest

from quad_mpc_ros.core.control.condensed import BOUNDED_IDX, ReachTest
from quad_mpc_ros.core.control.mpc import MPC, MpcOptions
from quad_mpc_ros.core.control.weights import PAPER_LEARNED
from quad_mpc_ros.core.experiments.episode import hover_state

AGGRESSIVE_Q = np.array([512.0] * 3 + [1.0] * 9)  # bounds active early (test_mpc_formulations)
WEIGHTS = {"paper": (PAPER_LEARNED.q, PAPER_LEARNED.r), "aggressive": (AGGRESSIVE_Q, np.ones(4))}


def rows_hold(maps, e0: np.ndarray, du1: float, phi: float, theta: float, n: int,
              quantity: np.ndarray) -> bool:
    """Eq. 12 row by row for the closed form toward the steady state (the exact check)."""
    y = maps.cf_step[4:] @ e0 + maps.cf_add
    y[:n] += du1
    y[n:] += np.where(quantity == 0, phi, 0.0) + np.where(quantity == 1, theta, 0.0)
    return bool(((maps.cf_lo <= y) & (y <= maps.cf_hi)).all())


@pytest.fixture(params=sorted(WEIGHTS))
def problem(request):
    q, r = WEIGHTS[request.param]
    form = MPC(q=q, r=r, options=MpcOptions(offset_free=True)).formulation
    return form.problem, form.setup


def test_the_reach_test_never_passes_a_broken_bound(problem, rng):
    prob, setup = problem
    reach, n = prob.maps.reach, setup.horizon
    assert isinstance(reach, ReachTest) and BOUNDED_IDX[:2] == (3, 4)  # phi, theta shift
    passed = failed_rows = 0
    for scale in np.geomspace(1e-4, 3.0, 40):
        for _ in range(25):
            e0 = rng.normal(0.0, scale, 12)
            du1 = float(rng.uniform(-1.0, 1.0))
            phi, theta = rng.uniform(-0.2, 0.2, 2).tolist()
            exact = rows_hold(prob.maps, e0, du1, phi, theta, n, prob.rows.quantity)
            if reach.holds(e0, du1, phi, theta):
                passed += 1
                assert exact, (scale, e0, du1, phi, theta)
            failed_rows += not exact
    assert passed > 100 and failed_rows > 100  # both outcomes were tried


def test_the_reach_test_passes_the_step_near_the_target(problem, rng):
    prob, _ = problem
    for _ in range(50):  # mm and mrad errors, a hover's offsets
        e0 = rng.normal(0.0, 2e-3, 12)
        assert prob.maps.reach.holds(e0, 0.1, 0.01, -0.01)
    assert not prob.maps.reach.holds(np.full(12, np.nan), 0.0, 0.0, 0.0)  # NaN: the rows decide


@pytest.mark.parametrize("weights", sorted(WEIGHTS))
def test_tracking_steps_answer_as_the_row_check_does(weights, rng):
    q, r = WEIGHTS[weights]
    a, b = (MPC(q=q, r=r, options=MpcOptions(offset_free=True)) for _ in range(2))
    form = b.formulation  # the same formulation without the test: every row checked
    form.problem = dataclasses.replace(form.problem, maps=dataclasses.replace(form.problem.maps, reach=None))
    target, methods = np.array([0.0, 0.0, 1.0, 0.0]), set()
    for k in range(60):
        x = hover_state((0.0, 0.0, 1.0))
        x += rng.normal(0.0, 0.002 if k % 3 else 0.4, 12)  # near the target, and farther out
        d = rng.normal(0.0, 0.3, 3)
        sa, sb = a.solve(x, target, disturbance=d), b.solve(x, target, disturbance=d)
        np.testing.assert_array_equal(sa.u, sb.u)
        assert sa.method == sb.method
        np.testing.assert_array_equal(sa.predicted_states, sb.predicted_states)
        methods.add(sa.method)
    assert methods == {"closed_form", "qp"}  # both kinds of step were compared
