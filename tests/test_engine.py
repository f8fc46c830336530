"""The population engine: its step against the equations and SB3, learners independent of each other, divergence."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback

from envs.pendulum import PendulumParams, pendulum_reset, pendulum_step
from sb3_i2nac import I2NAC, Ramp
from sb3_i2nac import kernels as K
from sb3_i2nac.config import DEFAULTS, ramp_value
from sb3_i2nac.sweep.engine import CRITICS, QUANTITIES, LearnerSpec, Population, learner_key

STATE = ("theta", "w", "v", "e", "z", "q", "qdot", "_phi", "active", "diverged_episode", "diverged_quantity")


def _population(k=1, critic="td", alpha_v=1e-3, **kw):
    spec = LearnerSpec(warmup_episodes=0, episode_steps=100, **kw)
    return Population([1e-2] * k, [alpha_v] * k, [1e-3] * k, [1e-2] * k, spec, seed=0, critic=critic)


def _assert_same_learners(a: Population, rows_a, b: Population, rows_b) -> None:
    """Rows ``rows_a`` of ``a`` and ``rows_b`` of ``b`` hold the same learners' states, bit for bit."""
    for name in STATE:
        np.testing.assert_array_equal(getattr(a, name)[rows_a], getattr(b, name)[rows_b], err_msg=name)


@pytest.mark.parametrize("critic", CRITICS)
def test_engine_step_equals_updates_by_hand(critic):
    """One engine step reproduced from the public numpy pieces and the equations written out here."""
    alpha_v = 0.05  # large enough that the three critic steps differ clearly
    pop = _population(k=1, critic=critic, alpha_v=alpha_v)
    spec, policy, key = pop.spec, pop.policy, pop.keys[0]
    np.testing.assert_array_equal(pop.theta, np.asarray(policy.initial_theta(pop.keys)))  # theta0: the key's
    pop.reset_episode()
    # the episode start: q0 = pi (2u - 1) from the key's reset stream at the episode index, qdot0 = 0
    q0, _ = pendulum_reset(K.uniform(key, K.STREAM_RESET, 0))
    assert pop.q[0] == q0 and pop.qdot[0] == 0.0 and not pop.e.any() and not pop.z.any()
    pop.step(5)
    theta, w, v, e, z = (getattr(pop, name).copy() for name in ("theta", "w", "v", "e", "z"))
    q, qdot, phi_engine = pop.q.copy(), pop.qdot.copy(), pop._phi.copy()
    assert np.abs(v).sum() > 0 and np.abs(w).sum() > 0
    reward = pop.step()

    # the same step, written out with the public pieces: the noise at counter episode * episode_steps + 5
    noise = np.array([[K.standard_normal(key, K.STREAM_NOISE, 0 * spec.episode_steps + 5)]])
    obs = np.stack([q, qdot], -1)
    action, psi, _ = policy.sample_and_psi(theta, obs, noise)
    q2, qd2, r = pendulum_step(q, qdot, action[..., 0], PendulumParams())
    phi = policy.value_basis.features(obs)
    np.testing.assert_allclose(phi, phi_engine, rtol=1e-12, atol=1e-14)  # the engine's features of s, carried
    phi2 = policy.value_basis.features(np.stack([q2, qd2], -1))
    gl = spec.gamma * spec.trace_lambda
    delta = r + spec.gamma * (phi2 * v).sum(-1) - (phi * v).sum(-1)  # TD error
    z = gl * z + phi  # critic trace
    e = gl * e + psi  # actor trace
    phi_z, z_z = (phi * z).sum(-1), (z * z).sum(-1)
    assert phi_z[0] > 0  # the exact implicit solution, not its clipped branch
    scale = {
        "td": alpha_v,
        "implicit": alpha_v / (1.0 + alpha_v * phi_z),  # implicit TD(lambda), Sherman-Morrison
        "normalized": alpha_v / (1.0 + alpha_v * z_z),
        # ObGD at its default kappa: alpha_v / max(1, alpha_v kappa max(|delta|, 1) ||z||_1)
        "obgd": alpha_v
        / np.maximum(1.0, alpha_v * DEFAULTS["critic_kappa"] * np.maximum(abs(delta), 1.0) * abs(z).sum(-1)),
    }[critic]
    if critic == "obgd":
        scale = scale[:, None]
    v_td = v + alpha_v * delta[:, None] * z
    v = v + scale * delta[:, None] * z
    assert critic == "td" or not np.allclose(v, v_td, rtol=1e-3, atol=0)
    eta = 1.0 / (1.0 + 1e-2 * (e * e).sum(-1))  # Theorem 1, beta = 1e-2
    w = w + 1e-2 * eta[:, None] * (delta - (w * psi).sum(-1))[:, None] * e  # eq. 9, alpha = 1e-2
    theta = theta + 1e-3 * w  # warm-up over (0 episodes): the policy step, alpha_theta = 1e-3
    expected = {"theta": theta, "w": w, "v": v, "e": e, "z": z, "q": q2, "qdot": qd2, "_phi": phi2}
    for name, value in expected.items():
        np.testing.assert_allclose(getattr(pop, name), value, rtol=1e-12, atol=1e-14, err_msg=name)
    np.testing.assert_allclose(reward, r, rtol=1e-12, atol=1e-14)
    assert pop.steps_in_episode == 6


def test_a_learner_of_a_population_equals_the_learner_alone():
    """Learner i of K (its own key) equals the same learner alone, bit for bit: after episodes in which others
    diverge, and after the population was compacted."""
    k = 8
    hyper = dict(
        alpha=[1.0, 1e-2, 0.5, 1e-3, 1.0, 1e-2, 5.0, 1e-2],
        alpha_v=[1e-3, 1e-2, 1e-3, 1e-4, 1e-3, 0.05, 1e-3, 1e-3],
        alpha_theta=[1e-3, 1e-4, 1e-3, 1e-5, 1e-3, 1e-3, 1e-4, 1e-3],
        beta=[0.0, 1e-2, 0.0, 1.0, 1.0, 0.0, 0.0, 1e-2],
    )
    critic = ["td", "implicit", "normalized"] * 2 + ["td", "td"]
    keys = [learner_key("alone", i) for i in range(k)]
    spec = LearnerSpec(warmup_episodes=1, episode_steps=200)
    big = Population(**hyper, spec=spec, critic=critic, keys=keys)
    rewards = [big.run_episode() for _ in range(2)]
    diverged = big.diverged_episode >= 0
    assert diverged.any() and not diverged.all()  # some learners froze (NTD at alpha = 1, 5), others did not
    big.compact()
    assert big.num_learners == int((~diverged).sum())
    rewards.append(big.run_episode())
    episode, quantity = big.divergence_record()
    for i in range(k):
        alone = Population(
            *(v[i : i + 1] for v in hyper.values()), spec, critic=critic[i : i + 1], keys=keys[i : i + 1]
        )
        mine = [alone.run_episode() for _ in range(3)]
        np.testing.assert_array_equal(np.array(mine)[:, 0], np.array(rewards)[:, i], err_msg=str(i))
        assert (alone.diverged_episode[0], alone.diverged_quantity[0]) == (episode[i], quantity[i])
        if not diverged[i]:
            _assert_same_learners(big, [int(np.flatnonzero(big.members == i)[0])], alone, [0])


def test_results_do_not_depend_on_the_thread_count():
    """The same population on 1 and on 2 numba threads: the same numbers, bit for bit."""
    k = 7
    hyper = ([1.0, 1e-2, 1e-2, 0.5, 1e-2, 1e-3, 1e-2], [1e-3] * 3 + [0.05] * 4, [1e-3] * k, [0.0, 1e-2] * 3 + [1.0])
    spec = LearnerSpec(warmup_episodes=1, episode_steps=150)
    before = numba.get_num_threads()
    out = {}
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            pop = Population(*hyper, spec, seed=3, critic=["td", "implicit", "normalized"] * 2 + ["td"])
            out[threads] = np.array([pop.run_episode() for _ in range(3)]), pop
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(out[1][0], out[2][0])
    assert np.isnan(out[1][0]).any()  # a learner diverged
    _assert_same_learners(out[1][1], slice(None), out[2][1], slice(None))


def test_an_episode_in_pieces_equals_the_episode_in_one_call():
    """reset_episode() and step(n) in pieces (noise at the episode's counters) end where run_episode() ends."""
    spec = LearnerSpec(warmup_episodes=1, episode_steps=50)
    hyper = ([1.0, 1e-2, 1.0, 1e-2], [1e-3] * 4, [1e-3] * 4, [0.0, 1e-2, 0.0, 1.0])
    whole, pieces = Population(*hyper, spec, seed=0), Population(*hyper, spec, seed=0)
    rewards = whole.run_episode()
    pieces.reset_episode()
    total = sum(pieces.step(n) for n in (1, 6, 20, 23))
    assert pieces.steps_in_episode == 50 and (whole.diverged_episode == 0).any()  # NTD at alpha = 1 froze
    _assert_same_learners(whole, slice(None), pieces, slice(None))
    active = whole.active
    np.testing.assert_allclose(rewards[active], total[active] / 50, rtol=1e-12)
    assert np.isnan(rewards[~active]).all()
    # the next episode, step by step, after end_episode(): past the warm-up, so the policy learns
    pieces.end_episode()
    assert (pieces.episode, pieces.steps_in_episode) == (1, 0)
    whole.run_episode()
    pieces.reset_episode()
    pieces.step(49)
    with pytest.raises(ValueError, match=r"would pass the episode's end \(49 of 50 steps done\)"):
        pieces.step(2)
    pieces.step(1)
    pieces.end_episode()
    _assert_same_learners(whole, slice(None), pieces, slice(None))
    assert whole.episode == pieces.episode == 2


def test_mixed_critics_equal_single_critic_populations():
    """A population with every critic: each learner equals a population of its critic alone (bit for bit);
    learners whose step is not TD(lambda)'s end elsewhere."""
    k, steps = 6, 40
    alpha_v = [0.05, 0.05, 0.05, 1e-3, 1e-3, 1e-3]
    alphas = dict(alpha=[1e-2] * k, alpha_v=alpha_v, alpha_theta=[1e-3] * k, beta=[1e-2] * k)
    spec = LearnerSpec(warmup_episodes=0)
    runs = {}
    for critic in ["td", "implicit", "normalized", ["td", "implicit", "normalized"] * 2, [0, 1, 2] * 2]:
        pop = Population(*alphas.values(), spec, seed=4, critic=critic)  # learner i: the same key in each
        pop.reset_episode()
        pop.step(steps)
        runs[str(critic)] = pop
    mixed = runs[str(["td", "implicit", "normalized"] * 2)]
    assert mixed.critic.tolist() == [0, 1, 2, 0, 1, 2]
    for i in range(k):
        alone = runs[CRITICS[i % 3]]
        for name in ("theta", "w", "v", "e", "z", "q", "qdot"):
            np.testing.assert_array_equal(getattr(mixed, name)[i], getattr(alone, name)[i], err_msg=f"{i} {name}")
            np.testing.assert_array_equal(getattr(runs[str([0, 1, 2] * 2)], name)[i], getattr(alone, name)[i])
    for i in (0, 3):
        for j in (1, 2):
            assert not np.allclose(runs[CRITICS[j]].v[i], runs["td"].v[i], rtol=1e-3)
    # the critic codes survive compaction
    mixed.active = np.array([True, False, True, True, False, True])
    mixed.compact()
    assert mixed.critic.tolist() == [0, 2, 0, 2] and mixed.members.tolist() == [0, 2, 3, 5]


@pytest.mark.parametrize("critic", ["lstd", ["td"] * 2, [4], [True]])
def test_bad_critic_codes_raise(critic):
    with pytest.raises(ValueError, match="critic"):
        Population([1e-2], [1e-3], [1e-3], [1e-2], critic=critic)


def test_population_checks_its_arguments():
    with pytest.raises(ValueError, match="keys has 1 entries, alpha has 2"):
        Population([1e-2] * 2, [1e-3] * 2, [1e-3] * 2, [1e-2] * 2, keys=[5])
    with pytest.raises(ValueError, match="beta has 1 entries, alpha has 2"):
        Population([1e-2] * 2, [1e-3] * 2, [1e-3] * 2, [1e-2])
    pop = Population([1e-2] * 2, [1e-3] * 2, [1e-3] * 2, [1e-2] * 2, seed=2)
    assert pop.keys.dtype == np.uint64 and pop.keys.tolist() == [learner_key(2, 0), learner_key(2, 1)]
    for name in ("theta", "w", "v", "e", "z", "q", "qdot", "_phi"):
        assert isinstance(getattr(pop, name), np.ndarray) and getattr(pop, name).dtype == np.float64, name


@pytest.mark.parametrize("policy_step", ["natural", "kl"])
def test_engine_step_agrees_with_sb3_i2nac(policy_step):
    """One SB3 I2NAC step and one engine step from the same state, observation and noise give the same update."""
    model = I2NAC(
        "MlpPolicy", "PendulumSwingUp-v0", seed=3, warmup_episodes=0, n_steps=1, policy_step=policy_step,
        fisher_rate=0.3,
    )  # fmt: skip
    model.learn(50)  # some non-trivial state
    theta, v = model.policy.theta.detach().numpy().copy(), model.policy.value_weights.detach().numpy().copy()
    w, e, z = (np.array(x) for x in (model.npg_estimate, model.actor_trace, model.critic_trace))
    fisher = model.fisher_estimate.copy()
    assert (fisher > 0).all() == (policy_step == "kl")  # only the kl step keeps the estimate
    obs = np.asarray(model._last_obs, dtype=np.float64)  # float32 observation, as the driver sees it
    key, counter = model.noise_key, model.noise_counter  # the model's next action noise
    model.learn(1, reset_num_timesteps=False)

    spec = LearnerSpec(
        warmup_episodes=0, gamma=model.gamma, trace_lambda=model.trace_lambda, episode_steps=10**6,
        policy_step=policy_step, fisher_rate=0.3,
    )  # fmt: skip
    pop = Population(
        [model.npg_learning_rate], [model.critic_learning_rate], [model.learning_rate], [model.beta], spec, keys=[key]
    )
    pop.reset_episode()
    pop.theta[:], pop.v[:], pop.w[:], pop.e[:], pop.z[:] = theta, v, w, e, z
    pop.fisher[:] = fisher
    pop.q[:], pop.qdot[:] = obs[:, 0], obs[:, 1]
    pop._phi[:] = pop.policy.value_basis.features(obs)
    pop.steps_in_episode = counter  # episode 0: the noise counter is the step within the episode
    pop.step()
    # the engine integrates from the float32-rounded observation in float64, the env from its float64 state
    np.testing.assert_allclose(pop.w[0], model.npg_estimate, rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(pop.v[0], model.policy.value_weights.detach().numpy(), rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(pop.theta[0], model.policy.theta.detach().numpy(), rtol=1e-6, atol=1e-9)
    assert not np.allclose(pop.theta[0], theta, rtol=1e-12, atol=0)  # the step moved theta
    np.testing.assert_allclose(pop.fisher[0], model.fisher_estimate, rtol=1e-4)


def test_divergence_freezes_the_learner_and_records_it():
    spec = LearnerSpec(warmup_episodes=10**6, episode_steps=500, divergence_threshold=1e6)
    pop = Population([5.0, 1e-2], [1e-3, 1e-3], [1e-4, 1e-4], [0.0, 1e-2], spec, seed=0)  # NTD alpha=5 vs I2NAC
    rewards = [pop.run_episode() for _ in range(4)]
    assert not bool(pop.active[0]) and bool(pop.active[1])
    assert QUANTITIES[int(pop.diverged_quantity[0])] == "w"
    ep = int(pop.diverged_episode[0])
    assert 0 <= ep < 4 and int(pop.diverged_episode[1]) == -1 and int(pop.diverged_quantity[1]) == -1
    assert all(np.isnan(r[0]) for r in rewards[ep:]) and not any(np.isnan(r[1]) for r in rewards)
    assert np.isfinite(pop.w[0]).all() and float(np.linalg.norm(pop.w[0])) <= 1e6  # last finite values kept
    frozen = {name: getattr(pop, name)[0].copy() for name in ("theta", "w", "v", "e", "z", "q", "qdot")}
    assert np.isnan(pop.run_episode()[0])
    for name, value in frozen.items():
        np.testing.assert_array_equal(getattr(pop, name)[0], value, err_msg=name)
    assert np.array_equal(pop.divergence_record()[0], pop.diverged_episode)


def test_population_state_of_another_population_is_refused():
    small, large = _population(k=2), _population(k=3)
    state = small.state_dict()
    with pytest.raises(ValueError, match="2 learners, this one 3"):
        large.load_state_dict(state)
    del state["theta"]
    with pytest.raises(ValueError, match=r"lacks \['theta'\]"):
        small.load_state_dict(state)


def test_kl_policy_step_runs_are_not_continued_from_final_states():
    """A store keeps theta, w, v of each run, not the kl step's running w^T F w: continuing would not be the
    same run, so it is refused with the reason."""
    pop = Population([1e-2], [1e-3], [1e-3], [1e-2], LearnerSpec(policy_step="kl"), seed=0)
    with pytest.raises(ValueError, match="'kl' policy step's running w\\^T F w is not in a store"):
        pop.continue_from(5, np.full(1, -1), np.full(1, -1), pop.theta, pop.w, pop.v)


def test_ramped_policy_step_is_the_by_hand_schedule_and_sb3s_ramp():
    """``alpha_theta_growth``: the engine steps with alpha_theta ramped per episode — the same runs as a constant
    population whose alpha_theta is set by hand each episode to the ramp's value — and that value is, bit for bit,
    what SB3 reads from ``Ramp`` at each rollout of ``learn(growth_episodes * episode_steps)``."""
    spec = LearnerSpec(warmup_episodes=1, episode_steps=50, alpha_theta_growth=4.0, growth_episodes=3)
    plain = LearnerSpec(warmup_episodes=1, episode_steps=50)
    base = np.array([1e-3, 2e-3])
    ramped, by_hand, constant = (Population([1e-2] * 2, [1e-3] * 2, base, [1e-2] * 2, s, seed=4)
                                 for s in (spec, plain, plain))  # fmt: skip
    expected = [base, base * 2, base * 3, base * 4, base * 4]  # episodes 0..4: 1x -> 4x over 3 episodes, then held
    for episode in range(5):
        np.testing.assert_allclose(spec.alpha_theta_at(base, episode), expected[episode], rtol=1e-12)
        by_hand.alpha_theta[:] = spec.alpha_theta_at(base, episode)
        np.testing.assert_array_equal(ramped.run_episode(), by_hand.run_episode())
        constant.run_episode()
        np.testing.assert_array_equal(ramped.theta, by_hand.theta)
    np.testing.assert_array_equal(ramped.alpha_theta, base)  # the base step sizes are kept
    assert not np.allclose(ramped.theta, constant.theta, rtol=1e-9, atol=0)  # the ramp changed the run
    assert ramp_value(1.0, 3.0, 1.5) == 1.0 and ramp_value(1.0, 3.0, -0.5) == 3.0  # held at both ends

    seen = []

    class Record(BaseCallback):
        def _on_rollout_start(self) -> None:
            seen.append(self.model.lr_schedule(self.model._current_progress_remaining))

        def _on_step(self) -> bool:
            return True

    model = I2NAC("MlpPolicy", "PendulumSwingUp-v0", seed=0, n_steps=50, learning_rate=Ramp(1e-3, 4e-3))
    model.learn(3 * 50, callback=Record())
    assert seen == [float(spec.alpha_theta_at(1e-3, episode)) for episode in range(3)] == [1e-3, 2e-3, 3e-3]
    exported = ramped.to_model(1)
    assert exported.learning_rate == Ramp(2e-3, 8e-3)
    with pytest.raises(ValueError, match="Ramp end must be a finite number >= 0"):
        Ramp(1e-3, float("nan"))
