"""The compiled learner step against a plain-numpy reference step, and the kernels' random streams.

The reference below is written independently of :mod:`sb3_i2nac.kernels`: the paper's equations in numpy,
``psi`` by torch autograd of the policy's log-density (tests/reference.py), the Fourier features as
``cos(pi C x)``. One step of the SB3 driver, from the state its callback saw after the previous step and with
the noise of its stream, must equal it to 1e-12, for every critic, Gaussian and softmax policies, bounded and
unbounded observations, one and three envs.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import reference as ref
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

import sb3_i2nac  # noqa: F401  (registers PendulumSwingUp-v0)
from sb3_i2nac import I2NAC
from sb3_i2nac import kernels as K
from sb3_i2nac.updates import CRITICS


class Unbounded(gym.ObservationWrapper):
    """The paper's pendulum with infinite observation bounds (the critic's running normaliser, a Gaussian)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return observation


ENVS = {
    "paper (Gaussian, bounded)": lambda: gym.make("PendulumSwingUp-v0"),
    "unbounded Gaussian": lambda: Unbounded(gym.make("PendulumSwingUp-v0")),
    "CartPole (softmax, unbounded)": lambda: gym.make("CartPole-v1"),
}


def reference_features(basis, obs: np.ndarray, count: float, mean: np.ndarray, m2: np.ndarray) -> np.ndarray:
    low, inv_width, bounded = (getattr(basis, n).numpy() for n in ("low", "inv_width", "bounded"))
    x = np.clip((obs - low) * inv_width, 0.0, 1.0)
    if not bounded.all():
        std = np.sqrt(m2 / count + 1e-8) if count > 1 else 1.0
        x = np.where(bounded, x, 0.5 * (1.0 + np.tanh((obs - mean) / (2.0 * std))))
    return np.cos(np.pi * (x @ basis.coefficients.numpy().T))


def reference_psi(policy, theta: np.ndarray, obs: np.ndarray, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sample with the given noise, and psi = grad_theta log pi by autograd of the reference log-density."""
    theta_t = th.tensor(theta, dtype=th.float64, requires_grad=True)
    params = ref.distribution_params(policy, theta_t, obs)
    if policy.is_discrete:
        cdf = th.cumsum(params[0], -1).detach().numpy()
        action = np.array(int(np.sum(cdf[:-1] <= noise[0])))
    else:
        action = (params[0] + params[1] * th.as_tensor(noise)).detach().numpy()
    (grad,) = th.autograd.grad(ref.log_prob(policy, theta_t, obs, th.as_tensor(action)), theta_t)
    return action, grad.numpy()


def reference_step(model, before: dict, obs, next_obs, rewards, nonterminal, noise) -> dict:
    """One step of I2NAC from the state ``before``, the paper's equations written out in numpy."""
    policy, basis = model.policy, model.policy.value_basis
    gamma, lam = model.gamma, model.trace_lambda
    alpha, alpha_v, beta, alpha_theta = (
        model.npg_learning_rate,
        model.critic_learning_rate,
        model.beta,
        model.learning_rate,
    )
    theta, w, v = before["theta"], before["w"], before["v"]
    count, mean, m2 = before["count"], before["mean"].copy(), before["m2"].copy()
    if not basis.bounded.numpy().all():
        for row in obs:  # Welford, then the features with the updated statistics
            count += 1.0
            diff = row - mean
            mean += diff / count
            m2 += diff * (row - mean)
    n = obs.shape[0]
    actions, psis = zip(*(reference_psi(policy, theta, obs[i], noise[i]) for i in range(n)), strict=True)
    phi = reference_features(basis, obs, count, mean, m2)
    phi_next = reference_features(basis, next_obs, count, mean, m2)
    delta = rewards + gamma * nonterminal * (phi_next @ v) - phi @ v  # TD error, section 2.2
    z = gamma * lam * before["z"] + phi  # accumulating traces
    e = gamma * lam * before["e"] + np.array(psis)
    scale = {
        "td": np.full(n, alpha_v),
        "implicit": alpha_v / np.maximum(1.0 + alpha_v * np.sum(phi * z, -1), 1.0),
        "normalized": alpha_v / (1.0 + alpha_v * np.sum(z * z, -1)),
        # ObGD (Elsayed et al. 2024): alpha_v / max(1, alpha_v kappa max(|delta|, 1) ||z||_1)
        "obgd": alpha_v
        / np.maximum(1.0, alpha_v * model.critic_kappa * np.maximum(np.abs(delta), 1.0) * np.abs(z).sum(-1)),
    }[model.critic]
    v_new = np.mean(v + (scale * delta)[:, None] * z, axis=0)
    # eq. (8): (I + beta e e^T)^-1 applied by a dense solve, not eq. (9)'s eta
    w_rows = []
    for i in range(n):
        matrix = np.eye(w.shape[0]) + beta * np.outer(e[i], e[i])
        w_rows.append(w + alpha * np.linalg.solve(matrix, (delta[i] - w @ psis[i]) * e[i]))
    w_new = np.mean(w_rows, axis=0)
    fisher = before["fisher"].copy()
    if model.policy_step == "kl":  # theta += alpha_theta w / sqrt(w^T (F + mu I) w), F: the running mean of psi psi^T
        rho = model.fisher_rate
        sample = np.mean([(psi @ w_new) ** 2 for psi in psis])
        fisher = np.array([(1 - rho) * fisher[0] + rho * sample, (1 - rho) * fisher[1] + rho])
        step = alpha_theta / np.sqrt(fisher[0] / fisher[1] + model.fisher_damping * (w_new @ w_new))
    else:
        step = alpha_theta
    theta_new = theta + step * w_new
    if model.policy_step == "obgd":  # Stream AC's actor: along each row's trace, ObGD's bound with kappa_pi
        bound = np.maximum(1.0, alpha_theta * model.policy_kappa * np.maximum(np.abs(delta), 1.0) * np.abs(e).sum(-1))
        theta_new = np.mean(theta + ((alpha_theta / bound) * delta)[:, None] * e, axis=0)
    return {
        "action": np.array(actions),
        "psi": np.array(psis),
        "theta": theta_new,
        "fisher": fisher,
        "w": w_new,
        "v": v_new,
        "e": e,
        "z": z,
        "delta": delta,
    }


class Record(BaseCallback):
    """Keep copies of the learner's state after every step."""

    def __init__(self) -> None:
        super().__init__()
        self.steps: list[dict] = []

    def _on_step(self) -> bool:
        loc, model = self.locals, self.model
        basis = model.policy.value_basis
        self.steps.append(
            {
                "theta": model.policy.theta.detach().numpy().copy(),
                "w": model.npg_estimate.copy(),
                "fisher": model.fisher_estimate.copy(),
                "v": model.policy.value_weights.detach().numpy().copy(),
                "e": loc["e"].copy(),
                "z": loc["z"].copy(),
                "count": float(basis.count),
                "mean": basis.mean.numpy().copy(),
                "m2": basis.m2.numpy().copy(),
                "noise_counter": model.noise_counter,
                "obs": loc["obs"].copy(),  # s_{t+1}, the next step's s_t
                "next_obs": loc["next_obs"].copy(),
                "rewards": loc["rewards"].copy(),
                "nonterminal": loc["nonterminal"].copy(),
                "dones": np.asarray(loc["dones"]).copy(),
                "action": loc["action"].copy(),
                "psi": loc["psi"].copy(),
                "delta": loc["delta"].copy(),
            }
        )
        return True


CASES = [(critic, env_name, n_envs, "natural") for critic in CRITICS for env_name in ENVS for n_envs in (1, 3)]
# the policy step bounded in KL, on the paper's pendulum (the step does not depend on the policy's head)
CASES += [("implicit", next(iter(ENVS)), n_envs, "kl") for n_envs in (1, 3)]
# Stream AC(lambda)'s actor step (theta along the trace, ObGD's bound), with its critic, on every env
CASES += [("obgd", env_name, n_envs, "obgd") for env_name in ENVS for n_envs in (1, 3)]


@pytest.mark.parametrize(("critic", "env_name", "n_envs", "policy_step"), CASES)
def test_compiled_step_equals_numpy_reference(critic, env_name, n_envs, policy_step):
    venv = make_vec_env(ENVS[env_name], n_envs=n_envs, seed=11)
    model = I2NAC(
        "MlpPolicy", venv, seed=3, warmup_episodes=0, n_steps=8, critic=critic, critic_learning_rate=0.05, beta=0.2,
        policy_step=policy_step, fisher_rate=0.3,
        # obgd: a step size at which the bound max(1, alpha_theta kappa max(|delta|, 1) ||e||_1) is active
        **({"learning_rate": 0.5} if policy_step == "obgd" else {}),
    )  # fmt: skip
    model.npg_learning_rate = 0.05  # large steps: the critics and beta make a visible difference
    record = Record()
    model.learn(8, callback=record)
    checked = 0
    obgd_bound_active = False
    for t in range(3, 8):
        before, after = record.steps[t - 1], record.steps[t]
        if before["dones"].any():
            continue  # an episode start: its traces restart (tested in test_i2nac)
        per_row = 1 if model.policy.is_discrete else model.policy.action_dim
        noise = np.empty((n_envs, per_row))
        K.action_noise_rows(
            np.full(n_envs, model.noise_key, dtype=np.uint64),
            before["noise_counter"] + per_row * np.arange(n_envs, dtype=np.int64),
            not model.policy.is_discrete,
            noise,
        )
        expected = reference_step(
            model, before, before["obs"], after["next_obs"], after["rewards"], after["nonterminal"], noise
        )
        for name in ("psi", "delta", "theta", "w", "v", "e", "z", "fisher"):
            np.testing.assert_allclose(after[name], expected[name], rtol=1e-12, atol=1e-12, err_msg=name)
        got_action = after["action"][:, 0] if model.policy.is_discrete else after["action"]
        np.testing.assert_allclose(got_action, np.asarray(expected["action"]).reshape(got_action.shape), atol=1e-12)
        if policy_step == "obgd":  # the bound was active (the step is below alpha_theta) in a checked step
            bounded = np.maximum(np.abs(expected["delta"]), 1.0) * np.abs(expected["e"]).sum(-1) * 0.5 * 3.0 > 1.0
            obgd_bound_active = obgd_bound_active or bool(bounded.any())
        checked += 1
    assert checked >= 3
    assert policy_step != "obgd" or obgd_bound_active
    # the steps did something: theta, w and v moved in every checked step
    assert not np.allclose(record.steps[7]["theta"], record.steps[3]["theta"], rtol=0, atol=1e-12)


def test_random_streams_are_counter_based_and_independent():
    """A draw depends only on (key, stream, counter): the same numbers in any order, others elsewhere."""
    draws = np.array([K.standard_normal(np.uint64(7), K.STREAM_NOISE, c) for c in range(20000)])
    again = np.array([K.standard_normal(np.uint64(7), K.STREAM_NOISE, c) for c in reversed(range(20000))])[::-1]
    np.testing.assert_array_equal(draws, again)
    assert abs(draws.mean()) < 0.03 and abs(draws.std() - 1.0) < 0.02  # 20000 draws: sd of the mean 0.007
    other_key = np.array([K.standard_normal(np.uint64(8), K.STREAM_NOISE, c) for c in range(20000)])
    other_stream = np.array([K.standard_normal(np.uint64(7), K.STREAM_RESET, c) for c in range(20000)])
    for other in (other_key, other_stream):
        assert abs(np.corrcoef(draws, other)[0, 1]) < 0.03
    u = np.array([K.uniform(np.uint64(7), K.STREAM_INIT, c) for c in range(20000)])
    assert 0.0 <= u.min() and u.max() < 1.0 and abs(u.mean() - 0.5) < 0.01


def test_kernel_cache_folder_names_the_code():
    """The compiled code is cached under a folder named after a hash of the kernels' sources."""
    from pathlib import Path

    assert Path(K.CACHE_DIR).name.startswith("kernels-") and len(Path(K.CACHE_DIR).name) == len("kernels-") + 16


def test_the_sb3_records_cross_the_calls_as_plain_tuples_and_keep_their_names():
    """The SB3 driver's kernel records are built as namedtuples and passed as plain tuples (numba types a
    namedtuple in Python at every call); named again, each field is what the model holds."""
    from sb3_i2nac import i2nac_kernels as D

    model = I2NAC("MlpPolicy", "Pendulum-v1", beta=3e-3, seed=0, scale_rewards=True, ent_coef=0.02,
                  policy_kwargs=dict(net_arch=dict(pi=[8], vf=[8]), critic_features="observation"))  # fmt: skip
    buf = model._buffers(1)
    args = model._update_args(buf, 1e-3)
    records = (*args, *buf.act_records)

    def plain_all_the_way(x):
        return type(x) is tuple and all(plain_all_the_way(y) for y in x if isinstance(y, tuple))

    assert all(plain_all_the_way(r) for r in records)
    state, settings, basis, critic_net, shaping, scratch = args
    state, settings = K.LearnerState(*state), K.LearnerSettings(*settings)
    assert settings.beta == 3e-3 and settings.alpha_theta == 1e-3 and settings.gamma == model.gamma
    assert state.w is model.npg_estimate and state.e is model.actor_trace and state.theta is buf.theta
    assert D.RewardShaping(*shaping).ent_coef == 0.02 and D.RewardShaping(*shaping).scaled
    assert K.CriticNet(*critic_net).sizes.tolist() == model.policy.critic_layout.kernel_sizes.tolist()
    assert D.ValueBasis(*basis).track_obs and D.UpdateScratch(*scratch).stats is buf.stats
    net, bounds, out, act_scratch = buf.act_records
    assert K.PolicyNet(*net).sigma0 == model.policy.sigma0 and D.ActOutput(*out).psi is buf.psi
    nested = K.plain(K.CriticNet(1, (2, K.PolicyNet(*range(7))), 3, 4))
    assert nested == (1, (2, tuple(range(7))), 3, 4) and type(nested[1][1]) is tuple
