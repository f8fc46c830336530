"""The learner step's two paths: the in-place one for a single row (``learner_step_one``) against the general one
(``learner_step_rows``, new vectors in scratch, tested before kept): the same values bit for bit wherever the
fast path's bounds prove the step within the threshold, and nothing written where they cannot."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_i2nac.kernels.learner import (
    NOT_PROVEN,
    LearnerSettings,
    LearnerState,
    learner_step,
    learner_step_one,
    learner_step_rows,
)

N_P, N_F = 39, 23  # not multiples of 4: the unrolled loops' remainders run too


def problem(seed: int, critic: int, policy_step: int, beta: float, threshold: float = 1e8):
    rng = np.random.default_rng(seed)
    state = LearnerState(
        rng.normal(size=N_P), rng.normal(size=N_P) * 0.1, rng.normal(size=N_F), rng.normal(size=(1, N_P)),
        rng.normal(size=(1, N_F)), np.array([0.3, 0.5]),
    )  # fmt: skip
    settings = LearnerSettings(0.99, 0.8, 1e-2, 5e-2, beta, 3e-2, critic, threshold, policy_step, 1e-3, 2.0, 1e-2, 3.0)
    rows = dict(grad_v=rng.normal(size=(1, N_F)), value=rng.normal(size=1), value_next=rng.normal(size=1),
                psi=rng.normal(size=(1, N_P)), reward=rng.normal(size=1), nonterminal=np.ones(1))  # fmt: skip
    return state, settings, rows


def copy(state):
    return LearnerState(*(x.copy() for x in state))


def scratch():
    return (np.zeros((1, N_P)), np.zeros((1, N_F)), np.zeros(N_P), np.zeros(N_F), np.zeros(N_P))


def args(rows):
    return rows["grad_v"], rows["value"], rows["value_next"], rows["psi"], rows["reward"], rows["nonterminal"]


@pytest.mark.parametrize("critic", [0, 1, 2, 3])
@pytest.mark.parametrize("policy_step", [0, 2])
@pytest.mark.parametrize("warm", [True, False])
@pytest.mark.parametrize("beta", [0.0, 1e-2])
def test_one_row_in_place_equals_the_general_path(critic, policy_step, warm, beta):
    for seed in range(3):
        state, settings, rows = problem(seed, critic, policy_step, beta)
        fast, slow = copy(state), copy(state)
        d_fast, d_slow, s_fast, s_slow = np.zeros(1), np.zeros(1), np.zeros(6), np.zeros(6)
        assert learner_step_one(fast, settings, warm, *args(rows), d_fast, s_fast) == -1
        assert learner_step_rows(slow, settings, warm, *args(rows), scratch(), d_slow, s_slow) == -1
        for name, a, b in zip(LearnerState._fields, fast, slow, strict=True):
            np.testing.assert_array_equal(a, b, err_msg=name)
        np.testing.assert_array_equal(d_fast, d_slow)
        np.testing.assert_array_equal(s_fast, s_slow)
        assert not np.array_equal(fast.w, state.w) and not np.array_equal(fast.e, state.e)  # a step was taken
        assert np.array_equal(fast.theta, state.theta) != warm


@pytest.mark.parametrize("policy_step", [0, 2])
def test_unproven_bounds_write_nothing_and_the_general_path_decides(policy_step):
    """With the threshold just above ||theta|| the bounds cannot exclude divergence: the fast path answers
    NOT_PROVEN and changes nothing; learner_step then gives the general path's answer (here theta diverges,
    its norm recorded, nothing applied)."""
    state, settings, rows = problem(0, 2, policy_step, 1e-2)
    threshold = float(np.linalg.norm(state.theta)) * (1 + 1e-12)
    settings = settings._replace(threshold=threshold)
    before = copy(state)
    deltas, stats = np.zeros(1), np.zeros(6)
    assert learner_step_one(state, settings, True, *args(rows), deltas, stats) == NOT_PROVEN
    for name, a, b in zip(LearnerState._fields, state, before, strict=True):
        np.testing.assert_array_equal(a, b, err_msg=name)
    assert not deltas.any() and not stats.any()
    general = copy(state)
    expected = learner_step_rows(general, settings, True, *args(rows), scratch(), np.zeros(1), np.zeros(6))
    assert learner_step(state, settings, True, *args(rows), scratch(), deltas, stats) == expected
    assert expected == 1 and stats[4] > threshold
    for name, a, b in zip(LearnerState._fields, state, before, strict=True):
        np.testing.assert_array_equal(a, b, err_msg=name)


def test_a_non_finite_input_goes_to_the_general_path():
    """A non-finite psi makes every bound non-finite: the general path refuses the step (w diverges first)."""
    state, settings, rows = problem(1, 2, 0, 1e-2)
    rows["psi"][0, 5] = np.inf
    before = copy(state)
    assert learner_step_one(state, settings, True, *args(rows), np.zeros(1), np.zeros(6)) == NOT_PROVEN
    assert learner_step(state, settings, True, *args(rows), scratch(), np.zeros(1), np.zeros(6)) == 0
    for name, a, b in zip(LearnerState._fields, state, before, strict=True):
        np.testing.assert_array_equal(a, b, err_msg=name)
