"""Save/load of I2NAC and INAC: everything needed to continue survives (after sb3-contrib's test_save_load)."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env

from sb3_i2nac import DEFAULTS, I2NAC, INAC

MODELS = [I2NAC, INAC]
PAPER_ENV = "PendulumSwingUp-v0"


def _state(model):
    """Everything that determines how a model continues learning."""
    return {
        "theta": model.policy.theta.detach().numpy().copy(),
        "v": model.policy.value_weights.detach().numpy().copy(),
        "w": model.npg_estimate.copy(),
        "e": model.actor_trace.copy(),
        "z": model.critic_trace.copy(),
        "episodes": model.episodes_completed,
        "normaliser": {k: t.numpy().copy() for k, t in model.policy.value_basis.state_dict().items()},
        "num_timesteps": model.num_timesteps,
    }


def _assert_same_state(a, b):
    for key in ("theta", "v", "w", "e", "z"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert a["episodes"] == b["episodes"] and a["num_timesteps"] == b["num_timesteps"]
    for key in a["normaliser"]:
        np.testing.assert_array_equal(a["normaliser"][key], b["normaliser"][key], err_msg=key)


@pytest.mark.parametrize("model_class", MODELS)
@pytest.mark.parametrize("env_id", [PAPER_ENV, "CartPole-v1"])  # CartPole: unbounded dims -> running stats
def test_save_load_without_env(tmp_path, model_class, env_id):
    model = model_class("MlpPolicy", env_id, seed=0, warmup_episodes=1, n_steps=500)
    model.learn(1500)
    obs = np.stack([model.observation_space.sample() for _ in range(8)])
    before = model.predict(obs, deterministic=True)[0]
    values_before = model.policy.predict_values(th.as_tensor(obs)).detach()
    state = _state(model)
    model.save(tmp_path / "model")

    loaded = model_class.load(tmp_path / "model")
    assert loaded.env is None
    _assert_same_state(state, _state(loaded))
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], before)
    assert th.equal(loaded.policy.predict_values(th.as_tensor(obs)).detach(), values_before)
    for name in (
        "npg_learning_rate",
        "critic_learning_rate",
        "beta",
        "gamma",
        "trace_lambda",
        "warmup_episodes",
        "critic",
    ):
        assert getattr(loaded, name) == getattr(model, name), name


@pytest.mark.parametrize("model_class", MODELS)
def test_load_and_continue_equals_continuing_in_memory(tmp_path, model_class):
    """A loaded model continues exactly as the original would have (same env seed after the forced reset)."""
    model = model_class("MlpPolicy", PAPER_ENV, seed=0, warmup_episodes=1, n_steps=250)
    model.learn(1500)  # ends mid-episode: traces are non-zero
    assert np.abs(model.actor_trace).sum() > 0
    model.save(tmp_path / "model")

    # SB3's load seeds the new env with the model's seed; seed both envs the same way after that
    model.set_env(make_vec_env(PAPER_ENV, n_envs=1))
    model.env.seed(7)
    model.learn(1500, reset_num_timesteps=False)

    loaded = model_class.load(tmp_path / "model", env=make_vec_env(PAPER_ENV, n_envs=1))
    loaded.env.seed(7)
    loaded.learn(1500, reset_num_timesteps=False)

    assert loaded.num_timesteps == model.num_timesteps == 3000
    _assert_same_state(_state(model), _state(loaded))


def test_ramp_policy_step_survives_save_load_and_continues_alike(tmp_path):
    """A Ramp learning rate is saved with the model; the loaded one continues as the original would."""
    from sb3_i2nac import Ramp

    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, warmup_episodes=1, n_steps=250, learning_rate=Ramp(1e-4, 4e-4))
    model.learn(1500)
    model.save(tmp_path / "model")
    model.set_env(make_vec_env(PAPER_ENV, n_envs=1))
    model.env.seed(7)
    model.learn(1500, reset_num_timesteps=False)
    loaded = I2NAC.load(tmp_path / "model", env=make_vec_env(PAPER_ENV, n_envs=1))
    assert loaded.learning_rate == Ramp(1e-4, 4e-4) and loaded.lr_schedule(0.0) == 4e-4
    loaded.env.seed(7)
    loaded.learn(1500, reset_num_timesteps=False)
    _assert_same_state(_state(model), _state(loaded))


@pytest.mark.parametrize("critic", ["implicit", "normalized"])
def test_critic_survives_save_load_and_is_used(tmp_path, critic):
    """The critic is saved, restored, and a loaded model continues with it exactly as the original."""
    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, warmup_episodes=0, n_steps=250, critic=critic)
    model.learn(500)
    model.save(tmp_path / "model")
    assert I2NAC.load(tmp_path / "model").critic == critic

    model.set_env(make_vec_env(PAPER_ENV, n_envs=1))
    model.env.seed(7)
    model.learn(500, reset_num_timesteps=False)
    loaded = I2NAC.load(tmp_path / "model", env=make_vec_env(PAPER_ENV, n_envs=1))
    loaded.env.seed(7)
    loaded.learn(500, reset_num_timesteps=False)
    _assert_same_state(_state(model), _state(loaded))
    # and differently from a TD(lambda) critic from the same file
    other = I2NAC.load(tmp_path / "model", env=make_vec_env(PAPER_ENV, n_envs=1), critic="td")
    other.env.seed(7)
    other.learn(500, reset_num_timesteps=False)
    assert other.critic == "td"
    assert not np.array_equal(_state(other)["v"], _state(loaded)["v"])


def test_kl_policy_step_survives_save_load_and_old_files_get_the_natural_step(tmp_path):
    """policy_step, fisher_rate and the running w^T F w are saved; a loaded model continues exactly as the
    original; a file saved before the option existed loads with the paper's step."""
    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, warmup_episodes=0, n_steps=250, policy_step="kl", fisher_rate=0.01)
    model.learn(500)
    assert (model.fisher_estimate > 0).all()
    model.save(tmp_path / "model")
    loaded = I2NAC.load(tmp_path / "model", env=make_vec_env(PAPER_ENV, n_envs=1))
    assert (loaded.policy_step, loaded.fisher_rate) == ("kl", 0.01)
    np.testing.assert_array_equal(loaded.fisher_estimate, model.fisher_estimate)
    model.set_env(make_vec_env(PAPER_ENV, n_envs=1))
    for m in (model, loaded):
        m.env.seed(7)
        m.learn(500, reset_num_timesteps=False)
    _assert_same_state(_state(model), _state(loaded))
    np.testing.assert_array_equal(loaded.fisher_estimate, model.fisher_estimate)
    with zipfile.ZipFile(tmp_path / "model.zip") as src, zipfile.ZipFile(tmp_path / "old.zip", "w") as dst:
        for item in src.infolist():
            payload = src.read(item.filename)
            if item.filename == "data":
                data = json.loads(payload)
                for key in ("policy_step", "fisher_rate", "fisher_estimate"):
                    del data[key]
                payload = json.dumps(data).encode()
            dst.writestr(item, payload)
    old = I2NAC.load(tmp_path / "old.zip")
    assert (old.policy_step, old.fisher_rate) == ("natural", DEFAULTS["fisher_rate"])
    np.testing.assert_array_equal(old.fisher_estimate, np.zeros(2))
    with pytest.raises(ValueError, match="policy_step must be one of"):
        I2NAC.load(tmp_path / "model", policy_step="adam")


def test_load_checks_critic_and_defaults_it_for_old_files(tmp_path):
    I2NAC("MlpPolicy", PAPER_ENV, seed=0, critic="normalized").save(tmp_path / "model")
    with pytest.raises(ValueError, match="critic must be one of"):
        I2NAC.load(tmp_path / "model", critic="lstd")
    # a file saved before the critic argument existed loads with the TD(lambda) critic
    with zipfile.ZipFile(tmp_path / "model.zip") as src, zipfile.ZipFile(tmp_path / "old.zip", "w") as dst:
        for item in src.infolist():
            payload = src.read(item.filename)
            if item.filename == "data":
                data = json.loads(payload)
                assert data.pop("critic") == "normalized"
                payload = json.dumps(data).encode()
            dst.writestr(item, payload)
    assert I2NAC.load(tmp_path / "old.zip").critic == "td"


def test_get_set_parameters_round_trip():
    source = I2NAC("MlpPolicy", PAPER_ENV, seed=0, warmup_episodes=0, n_steps=500).learn(1000)
    target = I2NAC("MlpPolicy", PAPER_ENV, seed=1)
    obs = np.stack([source.observation_space.sample() for _ in range(5)])
    assert not np.array_equal(target.predict(obs, deterministic=True)[0], source.predict(obs, deterministic=True)[0])
    params = source.get_parameters()
    assert set(params["policy"]) >= {"theta", "value_weights", "value_basis.mean"}
    target.set_parameters(params)
    np.testing.assert_array_equal(
        target.predict(obs, deterministic=True)[0], source.predict(obs, deterministic=True)[0]
    )
    # the rollout loop learns from the loaded parameters: its first update starts from them
    theta_loaded = target.policy.theta.detach().clone()
    target.warmup_episodes, target.n_steps = 0, 1  # exactly one env step
    target.learn(1)
    step = target.policy.theta.detach() - theta_loaded
    np.testing.assert_allclose(step.numpy(), target.learning_rate * target.npg_estimate, rtol=1e-10, atol=1e-15)


def test_load_with_more_envs_resizes_traces(tmp_path):
    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, n_steps=100).learn(200)
    model.save(tmp_path / "model")
    loaded = I2NAC.load(tmp_path / "model", env=make_vec_env(PAPER_ENV, n_envs=3, seed=0))
    loaded.learn(300, reset_num_timesteps=False)
    assert loaded.actor_trace.shape == (3, loaded.policy.num_params)
    assert loaded.num_timesteps == 500


def test_corrupt_file_raises(tmp_path):
    path = tmp_path / "broken.zip"
    path.write_bytes(b"this is not a zip archive")
    with pytest.raises(ValueError):
        I2NAC.load(path)


def test_load_kwargs_are_checked_like_constructor_arguments(tmp_path):
    I2NAC("MlpPolicy", PAPER_ENV, seed=0).save(tmp_path / "model")
    loaded = I2NAC.load(tmp_path / "model", npg_learning_rate="1e-3", learning_rate="5e-5")
    assert loaded.npg_learning_rate == 1e-3 and loaded.learning_rate == 5e-5
    with pytest.raises(ValueError, match="critic_learning_rate"):
        I2NAC.load(tmp_path / "model", critic_learning_rate=-1.0)


def test_non_finite_parameters_are_reported_at_load(tmp_path):
    """A zip whose theta holds a nan (corrupted, hand-edited) is refused at load, naming the tensor."""
    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, n_steps=10)
    model.learn(10)
    path = tmp_path / "model.zip"
    model.save(path)
    params = model.get_parameters()
    params["policy"]["theta"][3] = float("nan")
    with pytest.raises(ValueError, match=r"non-finite values in policy\.theta"):
        model.set_parameters(params)
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "policy.pth":
                import io

                state = th.load(io.BytesIO(data), weights_only=False)
                state["value_weights"][0] = float("inf")
                buffer = io.BytesIO()
                th.save(state, buffer)
                data = buffer.getvalue()
            dst.writestr(item, data)
    with pytest.raises(ValueError, match=r"non-finite values in policy\.value_weights"):
        I2NAC.load(bad)
    assert np.isfinite(I2NAC.load(path).policy.theta.numpy()).all()  # the intact file still loads


def test_non_finite_action_is_the_policys_error_not_the_envs():
    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, n_steps=10)
    model.learn(10)
    model.policy.theta.data[0] = float("nan")
    steps = model.num_timesteps
    with pytest.raises(ValueError, match=r"policy\.theta.*cannot act"):
        model.learn(10, reset_num_timesteps=False)
    assert model.num_timesteps == steps  # nothing was sent to the env


def test_parameters_hold_only_learned_state():
    """get_parameters: theta, v and the normaliser's statistics, all float64; the basis' constants are rebuilt
    from the space (generic tools that scale or average every tensor work: no bool or integer tensor)."""
    model = I2NAC("MlpPolicy", "CartPole-v1", seed=0, n_steps=20)
    model.learn(40)
    params = model.get_parameters()["policy"]
    assert set(params) == {"theta", "value_weights", "value_basis.count", "value_basis.mean", "value_basis.m2"}
    assert all(t.dtype == th.float64 for t in params.values())
    before = model.policy.value_basis.features(np.ones((1, 4)))
    model.set_parameters({"policy": {name: t * 1.0 for name, t in params.items()}})
    np.testing.assert_array_equal(model.policy.value_basis.features(np.ones((1, 4))), before)


@pytest.mark.parametrize("env_id", [PAPER_ENV, "CartPole-v1"])
def test_zips_of_the_pre_release_format_are_refused_by_name(env_id):
    """Files of commit df46e3b (before 0.1.0) hold the basis' constants in the state dict and a numpy Generator
    for the action noise: load refuses them with a ValueError that names the format, not a torch KeyError."""
    name = "pendulumswingup" if env_id == PAPER_ENV else "cartpole"
    path = Path(__file__).parent / "data" / f"i2nac_{name}_df46e3b.zip"
    with zipfile.ZipFile(path) as archive:
        saved = th.load(io.BytesIO(archive.read("policy.pth")), weights_only=False)
    assert "value_basis.bounded" in saved  # the old format indeed
    with pytest.raises(ValueError, match="pre-release format"):
        I2NAC.load(path, env=make_vec_env(env_id, n_envs=1, seed=0))


def test_a_state_dict_with_the_basis_constants_is_refused():
    """The policy's own load_state_dict refuses the pre-release keys by name (set_parameters on a new model)."""
    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0)
    params = model.get_parameters()["policy"]
    params["value_basis.low"] = model.policy.value_basis.low.clone()
    with pytest.raises(ValueError, match="Fourier basis' low: a pre-release format"):
        model.set_parameters({"policy": params})
