"""Tests of the pendulum swing-up environment (I2NAC paper, section 5)."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

import envs
from envs import PendulumParams, PendulumSwingUpEnv, pendulum_step
from envs.pendulum import pendulum_reset, pendulum_transition, wrap_angle

PI = math.pi


def make_at(q: float, qdot: float, **kwargs: float) -> PendulumSwingUpEnv:
    env = PendulumSwingUpEnv(**kwargs)
    env.reset(seed=0, options={"state": (q, qdot)})
    return env


def test_params_defaults_are_the_paper_constants() -> None:
    p = PendulumParams()
    assert (p.mass, p.length, p.gravity, p.friction, p.dt, p.max_speed, p.torque_scale) == (
        1.0,
        1.0,
        9.8,
        0.01,
        0.02,
        15.0,
        5.0,
    )
    env = PendulumSwingUpEnv()
    assert env.params == p
    with pytest.raises(AttributeError):
        p.dt = 0.1  # type: ignore[misc]


def test_one_step_by_hand() -> None:
    env = make_at(0.5, 1.0)
    obs, reward, terminated, truncated, info = env.step(np.array([0.5], dtype=np.float32))
    # m = l = 1, g = 9.8, mu = 0.01, dt = 0.02, tau = 5 * 0.5 = 2.5; semi-implicit Euler.
    qddot = -0.01 * 1.0 + 9.8 * math.sin(0.5) + 2.5
    assert qddot == pytest.approx(7.188370278321189, rel=1e-14)
    qdot1 = 1.0 + 0.02 * qddot
    q1 = 0.5 + 0.02 * qdot1
    r1 = math.cos(q1) - (qdot1 / (15.0 * PI)) ** 2
    np.testing.assert_allclose(qdot1, 1.1437674055664238, rtol=1e-14)
    np.testing.assert_allclose(q1, 0.5228753481113285, rtol=1e-14)
    np.testing.assert_allclose(env.state, [q1, qdot1], rtol=1e-12)
    np.testing.assert_allclose(obs, np.array([q1, qdot1], dtype=np.float32), rtol=1e-7)
    assert obs.dtype == np.float32 and obs.shape == (2,)
    np.testing.assert_allclose(reward, r1, rtol=1e-12)
    assert isinstance(reward, float)
    assert terminated is False and truncated is False and info == {}


def test_action_is_clipped() -> None:
    big = make_at(0.3, -2.0)
    one = make_at(0.3, -2.0)
    big.step(np.array([7.0]))
    one.step(np.array([1.0]))
    np.testing.assert_array_equal(big.state, one.state)
    lo = make_at(0.3, -2.0)
    lo.step(np.array([-100.0]))
    qdot1 = -2.0 + 0.02 * (0.02 + 9.8 * math.sin(0.3) - 5.0)
    np.testing.assert_allclose(lo.state[1], qdot1, rtol=1e-14)


def test_reward_values() -> None:
    p = PendulumParams()
    # Upright at rest stays upright at rest (sin 0 = 0): reward exactly 1.
    q, qdot, r = pendulum_step(np.float64(0.0), np.float64(0.0), np.float64(0.0), p)
    assert (float(q), float(qdot), float(r)) == (0.0, 0.0, 1.0)
    # Hanging down at rest is an equilibrium too (up to sin(pi) ~ 1e-16): reward -1.
    _, _, r = pendulum_step(np.float64(PI), np.float64(0.0), np.float64(0.0), p)
    np.testing.assert_allclose(r, -1.0, atol=1e-12)
    env = make_at(PI, 0.0)
    _, reward, *_ = env.step(np.zeros(1, dtype=np.float32))
    np.testing.assert_allclose(reward, -1.0, atol=1e-12)
    # With velocity: the formula on the state after the transition.
    q, qdot, r = pendulum_step(np.float64(0.2), np.float64(7.0), np.float64(-0.4), p)
    np.testing.assert_allclose(r, np.cos(q) - (qdot / (15.0 * PI)) ** 2, rtol=1e-14)
    # At full speed, upright: 1 - 1/pi^2; the 15 is max_speed.
    env = make_at(0.0, 15.0, friction=0.0, gravity=0.0)
    _, reward, *_ = env.step(np.ones(1))
    assert env.state[1] == 15.0
    np.testing.assert_allclose(reward, math.cos(env.state[0]) - 1.0 / PI**2, rtol=1e-14)
    env = make_at(0.0, 4.0, max_speed=4.0, friction=0.0, gravity=0.0)
    _, reward, *_ = env.step(np.ones(1))
    np.testing.assert_allclose(reward, math.cos(0.08) - 1.0 / PI**2, rtol=1e-14)


def test_wrapping_across_pi() -> None:
    env = make_at(PI - 0.01, 2.0)
    obs, *_ = env.step(np.zeros(1))
    q_raw = (PI - 0.01) + 0.02 * env.state[1]
    assert q_raw > PI
    np.testing.assert_allclose(env.state[0], q_raw - 2 * PI, rtol=1e-12)
    assert -PI <= env.state[0] < -PI + 0.05
    assert obs[0] < -3.0
    # And the other way.
    env = make_at(-PI + 0.01, -2.0)
    env.step(np.zeros(1))
    assert PI - 0.05 < env.state[0] <= PI
    # wrap_angle itself.
    np.testing.assert_allclose(
        wrap_angle(np.array([0.0, 3 * PI + 0.5, -PI - 0.5, 10.0])), [0, -PI + 0.5, PI - 0.5, 10 - 4 * PI]
    )
    # a float in, a float out
    wrapped = wrap_angle(3 * PI + 0.5)
    assert isinstance(wrapped, float)
    assert wrapped == pytest.approx(-PI + 0.5, rel=1e-14)


def test_speed_is_clipped() -> None:
    env = make_at(0.0, 14.99)
    env.step(np.ones(1))
    assert env.state[1] == 15.0
    env = make_at(0.0, -14.99)
    env.step(-np.ones(1))
    assert env.state[1] == -15.0
    # A big torque for many steps, no gravity, no friction: speed saturates at max_speed.
    env = make_at(0.0, 0.0, gravity=0.0, friction=0.0, torque_scale=100.0)
    speeds = []
    for _ in range(200):
        obs, *_ = env.step(np.ones(1))
        speeds.append(env.state[1])
        assert env.observation_space.contains(obs)
    assert max(speeds) == 15.0
    assert speeds[-1] == 15.0
    # tau = 100, dt = 0.02: +2 per step, so 14 after 7 steps and clipped to 15 at the 8th.
    np.testing.assert_allclose(speeds[:7], 2.0 * np.arange(1, 8), rtol=1e-12)
    assert speeds[7] == 15.0


def test_truncation_at_1000_steps() -> None:
    env = gym.make("PendulumSwingUp-v0")
    assert env.spec is not None and env.spec.max_episode_steps == 1000
    env.reset(seed=3)
    for t in range(1, 1001):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert terminated is False
        assert truncated is (t == 1000)
    env.close()


def test_observations_in_bounds_and_reset_distribution() -> None:
    env = gym.make("PendulumSwingUp-v0")
    env.action_space.seed(0)
    q0s = []
    for episode in range(40):
        obs, _ = env.reset(seed=episode)
        assert env.observation_space.contains(obs)
        assert obs[1] == 0.0 and env.unwrapped.state[1] == 0.0
        assert -PI <= env.unwrapped.state[0] < PI
        q0s.append(env.unwrapped.state[0])
    assert np.std(q0s) > 1.0  # spread over [-pi, pi], not a constant
    env.reset(seed=123)
    for _ in range(1000):
        obs, reward, *_ = env.step(3.0 * env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert -1.0 - 1.0 / PI**2 <= reward <= 1.0
    # Same seed, same initial state; different seeds, different ones.
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    c, _ = env.reset(seed=8)
    np.testing.assert_array_equal(a, b)
    assert a[0] != c[0]
    env.close()


def test_pendulum_reset_function() -> None:
    u = np.array([0.0, 0.25, 0.5, 0.999])
    q0, qdot0 = pendulum_reset(u)
    np.testing.assert_allclose(q0, [-PI, -PI / 2, 0.0, PI * 0.998])
    np.testing.assert_array_equal(qdot0, np.zeros(4))
    # a float in, floats out
    q0f, qdot0f = pendulum_reset(0.25)
    assert isinstance(q0f, float) and isinstance(qdot0f, float)
    assert (q0f, qdot0f) == (-PI / 2, 0.0)


def reference_step(q: np.ndarray, qdot: np.ndarray, action: np.ndarray, p: PendulumParams):
    """The dynamics written out with numpy (the pre-kernel formula of envs/pendulum.py), as an oracle."""
    tau = p.torque_scale * np.clip(action, -1.0, 1.0)
    qddot = (-p.friction * qdot + p.mass * p.gravity * p.length * np.sin(q) + tau) / (p.mass * p.length**2)
    qdot_next = np.clip(qdot + p.dt * qddot, -p.max_speed, p.max_speed)
    q_next = ((q + p.dt * qdot_next + PI) % (2.0 * PI)) - PI
    return q_next, qdot_next, np.cos(q_next) - (qdot_next / (p.max_speed * PI)) ** 2


@pytest.mark.parametrize(
    "params", [PendulumParams(), PendulumParams(mass=0.7, length=1.3, gravity=3.0, friction=0.2, dt=0.05)]
)
def test_numpy_reference_and_env_agree(params: PendulumParams) -> None:
    rng = np.random.default_rng(0)
    k, steps = 6, 50
    p = params
    q_np = rng.uniform(-PI, PI, size=k)
    qdot_np = rng.uniform(-15.0, 15.0, size=k)
    actions = rng.uniform(-2.0, 2.0, size=(steps, k))
    q_ref, qdot_ref = q_np.copy(), qdot_np.copy()
    env_list = [make_at(q_np[i], qdot_np[i], **dataclasses.asdict(p)) for i in range(k)]
    for t in range(steps):
        q_np, qdot_np, r_np = pendulum_step(q_np, qdot_np, actions[t], p)
        assert isinstance(r_np, np.ndarray) and r_np.dtype == np.float64 and r_np.shape == (k,)
        q_ref, qdot_ref, r_ref = reference_step(q_ref, qdot_ref, actions[t], p)
        r_env = []
        for i, env in enumerate(env_list):
            _, r, *_ = env.step(np.array([actions[t, i]]))
            r_env.append(r)
        states = np.stack([env.state for env in env_list])
        np.testing.assert_allclose(q_np, q_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(qdot_np, qdot_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(r_np, r_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(states[:, 0], q_np, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(states[:, 1], qdot_np, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(r_env, r_np, rtol=1e-12, atol=1e-12)
        # the scalar kernel, with the constants in PendulumParams.constants()' order
        for i in range(k):
            one = pendulum_transition(float(states[i, 0]), float(states[i, 1]), 0.3, *p.constants())
            two = reference_step(states[i, 0], states[i, 1], 0.3, p)
            np.testing.assert_allclose(one, two, rtol=1e-12, atol=1e-12)


def test_params_constants_order() -> None:
    p = PendulumParams(mass=2.0, length=3.0, gravity=4.0, friction=5.0, dt=6.0, max_speed=7.0, torque_scale=8.0)
    assert p.constants() == (2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)
    assert all(isinstance(c, float) for c in p.constants())


def test_array_function_batch_shapes() -> None:
    p = PendulumParams()
    rng = np.random.default_rng(1)
    q = rng.uniform(-PI, PI, size=(3, 4))
    qdot = rng.uniform(-15.0, 15.0, size=(3, 4))
    action = rng.uniform(-2.0, 2.0, size=(3, 4))
    out = pendulum_step(q, qdot, action, p)
    assert all(isinstance(o, np.ndarray) and o.shape == (3, 4) and o.dtype == np.float64 for o in out)
    flat = pendulum_step(q.reshape(-1), qdot.reshape(-1), action.reshape(-1), p)
    for o, f in zip(out, flat, strict=True):
        np.testing.assert_array_equal(o.reshape(-1), f)
    # broadcasting: one action for every pendulum, a column of velocities
    out_b = pendulum_step(q, qdot[:, :1], 0.5, p)
    assert all(o.shape == (3, 4) for o in out_b)
    expected = pendulum_step(q, np.broadcast_to(qdot[:, :1], (3, 4)), np.full((3, 4), 0.5), p)
    for o, e in zip(out_b, expected, strict=True):
        np.testing.assert_array_equal(o, e)
    # float32 inputs are computed (and returned) in float64
    out32 = pendulum_step(q.astype(np.float32), qdot.astype(np.float32), action.astype(np.float32), p)
    assert all(o.dtype == np.float64 for o in out32)
    ref32 = reference_step(*(x.astype(np.float32).astype(np.float64) for x in (q, qdot, action)), p)
    for o, r in zip(out32, ref32, strict=True):
        np.testing.assert_allclose(o, r, rtol=1e-12, atol=1e-12)


def test_check_env_passes_without_warnings() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(PendulumSwingUpEnv(), warn=True)
        check_env(PendulumSwingUpEnv(render_mode="rgb_array"), warn=True, skip_render_check=False)
    assert [str(w.message) for w in caught if issubclass(w.category, UserWarning)] == []


def test_render() -> None:
    assert PendulumSwingUpEnv().render() is None
    env = make_at(0.0, 0.0, render_mode="rgb_array")
    up = env.render()
    assert isinstance(up, np.ndarray) and up.dtype == np.uint8 and up.shape == (200, 200, 3)
    assert up.min() < 100 and up.max() == 255
    # q = 0 points up: dark pixels above the centre, none below the pivot dot.
    assert (up[20:90, 95:105] < 100).any()
    assert not (up[115:, :] < 100).any()
    env.reset(options={"state": (PI / 2, 0.0)})
    right = env.render()
    assert right.shape == (200, 200, 3) and not np.array_equal(up, right)
    assert (right[95:105, 115:190] < 100).any()  # positive q to the right
    assert int((up != right).any(axis=-1).sum()) > 100


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.01}, "dt"),
        ({"mass": 0.0}, "mass"),
        ({"length": -1.0}, "length"),
        ({"max_speed": 0.0}, "max_speed"),
        ({"friction": -0.1}, "friction"),
        ({"gravity": -9.8}, "gravity"),
        ({"torque_scale": 0.0}, "torque_scale"),
        ({"dt": float("nan")}, "dt"),
        ({"mass": float("inf")}, "mass"),
        ({"length": "1"}, "length"),
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_bad_constructor_args(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        PendulumSwingUpEnv(**kwargs)


def test_bad_reset_state_and_action() -> None:
    env = PendulumSwingUpEnv()
    with pytest.raises(ValueError, match="state"):
        env.reset(options={"state": (0.0, float("nan"))})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.zeros(2))


def test_register_is_idempotent() -> None:
    envs.register_envs()
    envs.register_envs()
    spec = gym.spec("PendulumSwingUp-v0")
    assert spec.entry_point == "envs.pendulum:PendulumSwingUpEnv"
    assert spec.max_episode_steps == 1000


def _fresh(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


def test_make_in_fresh_process_with_module_prefix() -> None:
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'envs' not in sys.modules\n"
        "env = gym.make('envs:PendulumSwingUp-v0')\n"
        "obs, _ = env.reset(seed=0)\n"
        "print(env.spec.max_episode_steps, obs.shape, type(env.unwrapped).__name__)\n"
    )
    res = _fresh(code)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["1000", "(2,)", "PendulumSwingUpEnv"]


def test_make_after_importing_sb3_i2nac() -> None:
    res = _fresh("import gymnasium as gym, sb3_i2nac; print(gym.make('PendulumSwingUp-v0').spec.max_episode_steps)")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "1000"
