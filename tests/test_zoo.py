"""The rl-zoo3 launcher ``i2nac-zoo`` (sb3_i2nac.zoo): the real CLI end to end, on tiny budgets.

Every ``train``/``enjoy``/``record_video`` below is a subprocess ``python -m sb3_i2nac.zoo ...`` writing into
``tmp_path``; the in-process tests cover what needs no training (registration, the samplers, every config
entry building its model through the zoo's own ExperimentManager, the missing-extra message).
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch as th
import yaml

from sb3_i2nac import DEFAULTS, I2NAC, INAC, zoo
from sb3_i2nac.demo import RECOMMENDED

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {algo: ROOT / "zoo_configs" / f"{algo}.yml" for algo in ("i2nac", "inac")}
ENVS = [
    "PendulumSwingUp-v0",
    "Pendulum-v1",
    "MountainCarContinuous-v0",
    "CartPole-v1",
    "Acrobot-v1",
    "InvertedPendulum-v5",
    "InvertedDoublePendulum-v5",
    "Hopper-v5",
    "Walker2d-v5",
    "HalfCheetah-v5",
    "Ant-v5",
]
PAPER_ENV = "PendulumSwingUp-v0"
STEP_SIZES = ("npg_learning_rate", "critic_learning_rate", "beta")

needs_zoo = pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None, reason='needs "sb3-i2nac[zoo]"')


def run_zoo(*args: str, cwd: Path, timeout: float = 600, returncode: int = 0) -> subprocess.CompletedProcess:
    """``python -m sb3_i2nac.zoo ARGS``; fails the test with the output unless it exits with ``returncode``."""
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, "-m", "sb3_i2nac.zoo", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert proc.returncode == returncode, (
        f"exit {proc.returncode}\nSTDOUT:\n{proc.stdout[-4000:]}\nSTDERR:\n{proc.stderr[-4000:]}"
    )
    return proc


def read_monitor(path: Path) -> list[dict[str, str]]:
    lines = path.read_text().splitlines()
    assert lines[0].startswith("#"), lines[0]  # Monitor's JSON header
    return list(csv.DictReader(lines[1:]))


def load_config(path: Path) -> dict:
    """The zoo's saved config.yml (an OrderedDict dumped by PyYAML) as a dict."""
    return dict(yaml.load(path.read_text(), Loader=yaml.UnsafeLoader))


# --- launcher basics ------------------------------------------------------------------------------------------


def test_missing_zoo_exits_with_install_hint(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "rl_zoo3", None)  # `import rl_zoo3` now raises ImportError
    for name in [m for m in sys.modules if m.startswith("rl_zoo3.")]:
        monkeypatch.setitem(sys.modules, name, None)
    assert zoo.main(["train", "--algo", "i2nac", "--env", PAPER_ENV]) == 1
    err = capsys.readouterr().err
    assert 'pip install -e ".[zoo]" (from a clone of the repository)' in err and "rl_zoo3" in err


def test_usage_and_unknown_command(capsys):
    assert zoo.main(["--help"]) == 0
    assert "train,enjoy,record_video" in capsys.readouterr().out
    assert zoo.main([]) == 2
    assert zoo.main(["plot"]) == 2
    assert "unknown command 'plot'" in capsys.readouterr().err


def test_console_script_declared():
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["scripts"]["i2nac-zoo"] == "sb3_i2nac.zoo:main"
    assert any(dep.startswith("rl_zoo3") for dep in project["optional-dependencies"]["zoo"])


@needs_zoo
def test_register_fills_the_zoo_tables():
    import rl_zoo3
    from rl_zoo3 import exp_manager, hyperparams_opt

    zoo.register()
    assert rl_zoo3.ALGOS["i2nac"] is I2NAC and rl_zoo3.ALGOS["inac"] is INAC
    # the objects the zoo's ExperimentManager and train/enjoy scripts read are the same dicts
    assert exp_manager.ALGOS is rl_zoo3.ALGOS
    assert exp_manager.HYPERPARAMS_SAMPLER is hyperparams_opt.HYPERPARAMS_SAMPLER
    assert exp_manager.HYPERPARAMS_SAMPLER["i2nac"] is zoo.sample_i2nac_params
    assert exp_manager.HYPERPARAMS_CONVERTER["inac"] is zoo.convert_inac_params


# --- samplers ---------------------------------------------------------------------------------------------------


@needs_zoo
@pytest.mark.parametrize("algo", ["i2nac", "inac"])
def test_sampler_ranges_and_converter_round_trip(algo):
    import optuna

    sampler, converter = zoo.SAMPLERS[algo], zoo.CONVERTERS[algo]
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0), direction="maximize")
    sampled = []

    def objective(trial):
        params = sampler(trial, 1, 1, {})
        sampled.append(params)
        assert converter(trial.params) == params  # what --trial-id loads is what the trial trained with
        return 0.0

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study.optimize(objective, n_trials=40)
    keys = {"npg_learning_rate", "critic_learning_rate", "learning_rate", "gamma", "trace_lambda", "fourier_order"}
    for p in sampled:
        assert set(p) == (keys | {"beta"} if algo == "i2nac" else keys)
        assert 1e-4 <= p["npg_learning_rate"] <= 1e-1 and 1e-4 <= p["critic_learning_rate"] <= 1e-1
        assert 1e-7 <= p["learning_rate"] <= 1e-2 and 0.9 <= p["gamma"] <= 0.999
        if algo == "i2nac":
            assert p["beta"] >= p["npg_learning_rate"]  # Theorem 1's condition
    if algo == "i2nac":  # all four of the paper's beta rules occur
        rules = {round(p["beta"] / p["npg_learning_rate"], 6) if p["beta"] != 1.0 else "1" for p in sampled}
        assert {1.0, 2.0, 10.0, "1"} <= rules
    # log-uniform: the samples spread over the decades of the range
    decades = {math.floor(math.log10(p["learning_rate"])) for p in sampled}
    assert len(decades) >= 4


# --- the configs load through the zoo's own preprocessing ------------------------------------------------------


def _experiment(tmp_path: Path, algo: str, env_id: str, config: Path, trained_agent: str = "", **kwargs):
    from rl_zoo3.exp_manager import ExperimentManager

    zoo.register()
    return ExperimentManager(
        argparse.Namespace(),
        algo,
        env_id,
        str(tmp_path / "logs"),
        eval_freq=-1,
        config=str(config),
        trained_agent=trained_agent,
        seed=0,
        verbose=0,
        **kwargs,
    )


@needs_zoo
@pytest.mark.parametrize("algo", ["i2nac", "inac"])
def test_configs_cover_every_env_and_build(tmp_path, algo):
    entries = yaml.safe_load(CONFIGS[algo].read_text())
    assert set(entries) == set(ENVS)
    for env_id in ENVS:
        entry = entries[env_id]
        assert float(entry["n_timesteps"]) > 0 and entry["policy"] == "MlpPolicy"
        assert ("beta" in entry) == (algo == "i2nac")
        exp = _experiment(tmp_path, algo, env_id, CONFIGS[algo])
        model, _ = exp.setup_experiment()
        assert type(model) is zoo.ALGOS[algo] and exp.n_timesteps == int(float(entry["n_timesteps"]))
        for key in ("npg_learning_rate", "critic_learning_rate", "gamma", "trace_lambda"):
            assert isinstance(getattr(model, key), float) and getattr(model, key) == pytest.approx(float(entry[key]))
        rate = entry["learning_rate"]
        start = zoo.parse_ramp(rate).start if str(rate).startswith(zoo.RAMP_PREFIX) else float(rate)
        assert model.lr_schedule(1.0) == pytest.approx(start)
        assert model.warmup_episodes == entry["warmup_episodes"] and model.fourier_order == entry["fourier_order"]
        assert model.beta == (float(entry["beta"]) if algo == "i2nac" else 0.0)
        if "policy_kwargs" in entry:  # a string: the zoo evaluates it (with torch's nn in scope)
            kwargs = eval(entry["policy_kwargs"], {"nn": th.nn})
            assert model.policy.sigma0 == kwargs.get("sigma0", 0.01)
            arch = kwargs.get("net_arch", {})
            if isinstance(arch, dict) and arch.get("vf"):  # the deep entries: a critic network of those layers
                assert list(model.policy.critic_layout.sizes[1:-1]) == arch["vf"]
                assert model.policy.normalize_input == kwargs.get("normalize_input", False)
                assert model.policy.layer_norm == kwargs.get("layer_norm", False)
        for key in ("scale_rewards", "critic"):
            if key in entry:
                assert getattr(model, key) == entry[key], key
        assert (Path(exp.params_path) / "config.yml").is_file()
    # the paper's env: I2NAC offers the recommended swing-up setting (sb3_i2nac.demo.RECOMMENDED), INAC the
    # library's defaults (the paper's); both with the paper's gamma, lambda, basis and warm-up
    paper = entries[PAPER_ENV]
    for key in ("gamma", "trace_lambda"):
        assert float(paper[key]) == DEFAULTS[key], key
    assert paper["warmup_episodes"] == 100 and paper["fourier_order"] == 7
    if algo == "i2nac":
        rec = RECOMMENDED
        ramp = zoo.parse_ramp(paper["learning_rate"])  # the policy step ramps over the entry's n_timesteps
        assert (ramp.start, ramp.end) == (rec["alpha_theta"], rec["alpha_theta"] * rec["alpha_theta_growth"])
        assert paper["critic"] == rec["critic"] and float(paper["n_timesteps"]) == 3e6
        assert float(paper["npg_learning_rate"]) == rec["alpha"] and float(paper["beta"]) == rec["beta"]
        assert float(paper["critic_learning_rate"]) == rec["alpha_v"]
    else:
        for key in ("learning_rate", "npg_learning_rate", "critic_learning_rate"):
            assert float(paper[key]) == DEFAULTS[key], key


STRING_CONFIG = """
PendulumSwingUp-v0:
  n_timesteps: 1000
  policy: 'MlpPolicy'
  learning_rate: lin_1e-3
  npg_learning_rate: 1e-3
  critic_learning_rate: 5e-3
  beta: 1e-2
"""


@needs_zoo
def test_yaml_string_step_sizes_load(tmp_path):
    """PyYAML reads ``1e-3`` as a string; the zoo converts only learning_rate ("lin_..."), I2NAC the rest."""
    config = tmp_path / "strings.yml"
    config.write_text(STRING_CONFIG)
    assert all(isinstance(v, str) for k, v in yaml.safe_load(STRING_CONFIG)[PAPER_ENV].items() if k in STEP_SIZES)
    model, _ = _experiment(tmp_path, "i2nac", PAPER_ENV, config).setup_experiment()
    assert (model.npg_learning_rate, model.critic_learning_rate, model.beta) == (1e-3, 5e-3, 1e-2)
    assert model.lr_schedule(1.0) == pytest.approx(1e-3) and model.lr_schedule(0.5) == pytest.approx(5e-4)


@needs_zoo
def test_a_ramp_learning_rate_is_the_policy_step_ramp(tmp_path):
    """``learning_rate: ramp_<start>_<end>`` (the launcher's addition to the zoo's schedules) -> sb3_i2nac.Ramp;
    a malformed one is refused with its value; numbers and lin_ still go through the zoo's own code."""
    from sb3_i2nac import Ramp

    config = tmp_path / "ramp.yml"
    config.write_text(STRING_CONFIG.replace("lin_1e-3", "ramp_1e-5_4e-5"))
    model, _ = _experiment(tmp_path, "i2nac", PAPER_ENV, config).setup_experiment()
    assert model.learning_rate == Ramp(1e-5, 4e-5)
    assert (model.lr_schedule(1.0), model.lr_schedule(0.0)) == (1e-5, 4e-5)
    assert model.lr_schedule(0.5) == pytest.approx(2.5e-5, rel=1e-12)
    config.write_text(STRING_CONFIG.replace("lin_1e-3", "ramp_1e-5"))
    with pytest.raises(ValueError, match="learning_rate 'ramp_1e-5': a ramp is written ramp_<start>_<end>"):
        _experiment(tmp_path, "i2nac", PAPER_ENV, config).setup_experiment()


@needs_zoo
def test_continue_training_with_string_step_sizes(tmp_path):
    config = tmp_path / "strings.yml"
    config.write_text(STRING_CONFIG)
    I2NAC("MlpPolicy", PAPER_ENV, seed=0).save(tmp_path / "model.zip")
    model, _ = _experiment(tmp_path, "i2nac", PAPER_ENV, config, str(tmp_path / "model.zip")).setup_experiment()
    assert isinstance(model.npg_learning_rate, float)


# --- end to end: train, enjoy, continue, record_video ----------------------------------------------------------


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One tiny zoo training run: 2000 steps (two 1000-step episodes), evaluations at 1000 and 2000 steps."""
    cwd = tmp_path_factory.mktemp("zoo_train")
    proc = run_zoo(
        "train", "--algo", "i2nac", "--env", PAPER_ENV, "-conf", str(CONFIGS["i2nac"]),
        "-f", "logs", "-tb", "logs/tb", "-n", "2000", "--eval-freq", "1000", "--eval-episodes", "1",
        "--seed", "0", "--num-threads", "1", "-params", "warmup_episodes:1", "n_steps:500",
        cwd=cwd,
    )  # fmt: skip
    return cwd, cwd / "logs" / "i2nac" / f"{PAPER_ENV}_1", proc


@needs_zoo
def test_train_writes_the_zoo_layout(trained):
    cwd, run, proc = trained
    model_zip = run / f"{PAPER_ENV}.zip"
    assert model_zip.is_file() and (run / "best_model.zip").is_file()
    assert f"Saving to logs/i2nac/{PAPER_ENV}_1" in proc.stdout
    # Monitor: two complete episodes; the zoo's evaluation: at 1000 and 2000 steps
    episodes = read_monitor(run / "0.monitor.csv")
    assert [int(ep["l"]) for ep in episodes] == [1000, 1000]
    evaluations = np.load(run / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [1000, 2000] and evaluations["results"].shape == (2, 1)
    # the hyperparameters saved: YAML entry + command-line overrides
    config = load_config(run / PAPER_ENV / "config.yml")
    assert config["warmup_episodes"] == 1 and config["n_steps"] == 500 and config["beta"] == RECOMMENDED["beta"]
    assert "sb3_i2nac.zoo train" in (run / PAPER_ENV / "command.txt").read_text()
    # the model: trained past its warm-up
    model = I2NAC.load(model_zip)
    assert model.num_timesteps == 2000 and model.episodes_completed == 2 and model.warmup_done
    # TensorBoard: SB3's and I2NAC's scalars, in the zoo's layout tb/ENV/I2NAC_1
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (tb_run,) = (cwd / "logs" / "tb" / PAPER_ENV).iterdir()
    assert tb_run.name == "I2NAC_1"
    scalars = EventAccumulator(str(tb_run)).Reload().Tags()["scalars"]
    assert {"rollout/ep_rew_mean", "eval/mean_reward", "train/npg_norm", "train/eta_mean"} <= set(scalars)


@needs_zoo
def test_enjoy_runs_the_trained_model(trained, tmp_path):
    cwd, run, _ = trained
    proc = run_zoo(
        "enjoy", "--algo", "i2nac", "--env", PAPER_ENV, "-f", "logs", "--exp-id", "1", "--no-render", "-n", "1000",
        "--num-threads", "1", "--reward-log", str(tmp_path), cwd=cwd,
    )  # fmt: skip
    assert f"Loading logs/i2nac/{PAPER_ENV}_1/{PAPER_ENV}.zip" in proc.stdout
    assert "1 Episodes" in proc.stdout and "Mean episode length: 1000.00" in proc.stdout
    (episode,) = read_monitor(tmp_path / "0.monitor.csv")
    printed = float(re.search(r"Episode Reward: (-?[\d.]+)", proc.stdout).group(1))
    assert int(episode["l"]) == 1000 and float(episode["r"]) == pytest.approx(printed, abs=0.01)


@needs_zoo
def test_continue_training(trained):
    cwd, run, _ = trained
    run_zoo(
        "train", "--algo", "i2nac", "--env", PAPER_ENV, "-conf", str(CONFIGS["i2nac"]), "-f", "logs",
        "-i", str(run / f"{PAPER_ENV}.zip"), "-n", "1000", "--eval-freq", "-1", "--seed", "1",
        "--num-threads", "1", "-params", "warmup_episodes:1", "n_steps:500", cwd=cwd,
    )  # fmt: skip
    model = I2NAC.load(run.parent / f"{PAPER_ENV}_2" / f"{PAPER_ENV}.zip")
    first = I2NAC.load(run / f"{PAPER_ENV}.zip")
    # the learner's state carried over: 2 episodes before + 1 now; the critic kept learning from its weights
    assert model.episodes_completed == 3 and model.num_timesteps == 1000
    assert not np.array_equal(model.policy.theta.detach().numpy(), first.policy.theta.detach().numpy())


@needs_zoo
@pytest.mark.skipif(importlib.util.find_spec("moviepy") is None, reason="record_video needs moviepy")
def test_record_video(trained, tmp_path):
    cwd, _, _ = trained
    proc = run_zoo(
        "record_video", "--algo", "i2nac", "--env", PAPER_ENV, "-f", "logs", "--exp-id", "1", "-n", "50", "--no-render",
        "-o", str(tmp_path), cwd=cwd,
    )  # fmt: skip
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000, proc.stdout[-2000:]
    assert videos[0].name.startswith(f"final-model-i2nac-{PAPER_ENV}")


# --- tuning: a diverging trial is pruned; the journal storage is shared between processes ------------------


DIVERGING_COMMON = {"critic_learning_rate": 1e-3, "one_minus_gamma": 0.02, "trace_lambda": 0.9, "fourier_order": 7}


@needs_zoo
def test_optimize_prunes_diverging_trial_and_trial_id_trains_a_trial(tmp_path):
    import optuna

    storage_file = tmp_path / "study.log"
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(storage_file)))
    study = optuna.create_study(study_name="inac-zoo", storage=storage, direction="maximize")
    common = DIVERGING_COMMON
    # trial 0: alpha = 10 (outside the sampler's range, Optuna warns and uses it): INAC's explicit update
    # blows w past the divergence threshold within ~10 steps -> DivergenceError -> pruned
    study.enqueue_trial({"npg_learning_rate": 10.0, "learning_rate": 1e-7, **common})
    study.enqueue_trial({"npg_learning_rate": 1e-2, "learning_rate": 1e-3, **common})
    proc = run_zoo(
        "train", "--algo", "inac", "--env", PAPER_ENV, "-conf", str(CONFIGS["inac"]), "-f", "logs",
        "-optimize", "--storage", str(storage_file), "--study-name", "inac-zoo", "--n-trials", "2",
        "-n", "2000", "--n-evaluations", "1", "--eval-episodes", "1", "--no-optim-plots", "--seed", "0",
        "--num-threads", "1", "-params", "warmup_episodes:1", "n_steps:500", cwd=tmp_path,
    )  # fmt: skip
    assert "learning diverged: ||w||" in proc.stdout
    trials = optuna.load_study(study_name="inac-zoo", storage=storage).trials
    assert [t.state for t in trials] == [optuna.trial.TrialState.PRUNED, optuna.trial.TrialState.COMPLETE]
    assert trials[0].params["npg_learning_rate"] == 10.0 and math.isfinite(trials[1].value)
    assert len(list((tmp_path / "logs" / "inac").glob(f"report_{PAPER_ENV}_2-trials-2000-tpe-median_*.csv"))) == 1

    # another process reads the same journal: train trial 1's hyperparameters (through convert_inac_params)
    run_zoo(
        "train", "--algo", "inac", "--env", PAPER_ENV, "-conf", str(CONFIGS["inac"]), "-f", "logs",
        "--storage", str(storage_file), "--study-name", "inac-zoo", "--trial-id", "1", "-n", "1000",
        "--eval-freq", "-1", "--seed", "0", "--num-threads", "1", cwd=tmp_path,
    )  # fmt: skip
    run = tmp_path / "logs" / "inac" / f"{PAPER_ENV}_2"  # (the -optimize process made the folder _1, empty)
    config = load_config(run / PAPER_ENV / "config.yml")
    assert config["gamma"] == pytest.approx(0.98) and config["npg_learning_rate"] == 1e-2
    assert config["learning_rate"] == 1e-3 and "one_minus_gamma" not in config and "beta" not in config
    model = INAC.load(run / f"{PAPER_ENV}.zip")
    assert model.gamma == pytest.approx(0.98) and model.npg_learning_rate == 1e-2 and model.beta == 0.0


def _trial(optuna, npg_learning_rate: float, learning_rate: float, beta_rule: str):
    """A finished I2NAC trial of the sampler's parameters (what -optimize stores), made by hand."""
    params = {"npg_learning_rate": npg_learning_rate, "learning_rate": learning_rate, "beta_rule": beta_rule}
    params |= {"critic_learning_rate": 2e-3, "one_minus_gamma": 0.05, "trace_lambda": 0.7, "fourier_order": 5}
    floats = optuna.distributions.FloatDistribution
    distributions = {
        "npg_learning_rate": floats(*zoo.NPG_LEARNING_RATE_RANGE, log=True),
        "learning_rate": floats(*zoo.LEARNING_RATE_RANGE, log=True),
        "critic_learning_rate": floats(*zoo.CRITIC_LEARNING_RATE_RANGE, log=True),
        "one_minus_gamma": floats(*zoo.ONE_MINUS_GAMMA_RANGE, log=True),
        "trace_lambda": optuna.distributions.CategoricalDistribution(list(zoo.TRACE_LAMBDA_CHOICES)),
        "fourier_order": optuna.distributions.CategoricalDistribution(list(zoo.FOURIER_ORDER_CHOICES)),
        "beta_rule": optuna.distributions.CategoricalDistribution(list(zoo.BETA_RULES)),
    }
    return optuna.trial.create_trial(params=params, distributions=distributions, value=1.0)


@needs_zoo
def test_trial_id_0_trains_trial_0(tmp_path, capsys):
    """rl-zoo3 merges a stored trial only if ``trial_id`` is truthy; the launcher loads trial 0 like any other:
    the YAML entry, then the trial (through the converter), then ``-params`` on top."""
    import optuna
    from rl_zoo3.exp_manager import ExperimentManager

    storage_file = str(tmp_path / "study.log")
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(storage_file))
    study = optuna.create_study(study_name="zero", storage=storage, direction="maximize")
    study.add_trial(_trial(optuna, 3e-3, 7e-5, "10alpha"))  # trial 0
    study.add_trial(_trial(optuna, 2e-2, 4e-6, "1"))  # trial 1
    stored = {"storage": storage_file, "study_name": "zero"}
    zoo.register()
    entry = yaml.safe_load(CONFIGS["i2nac"].read_text())[PAPER_ENV]

    model, saved = _experiment(tmp_path, "i2nac", PAPER_ENV, CONFIGS["i2nac"], trial_id=0, **stored).setup_experiment()
    assert zoo.TRIAL_ZERO_MESSAGE in capsys.readouterr().out
    assert (model.npg_learning_rate, model.beta, model.lr_schedule(1.0)) == (3e-3, 10 * 3e-3, 7e-5)
    assert (model.critic_learning_rate, model.trace_lambda, model.fourier_order) == (2e-3, 0.7, 5)
    assert model.gamma == pytest.approx(0.95, abs=1e-15) and saved["npg_learning_rate"] == 3e-3
    assert model.critic == entry["critic"]  # the rest of the entry stays
    # the zoo's own reading of the same arguments: trial 0 skipped, the entry unchanged
    exp = _experiment(tmp_path, "i2nac", PAPER_ENV, CONFIGS["i2nac"], trial_id=0, **stored)
    hyperparams, _ = ExperimentManager.read_hyperparameters.wrapped(exp)
    assert hyperparams["npg_learning_rate"] == entry["npg_learning_rate"] != 3e-3
    # -params on top of trial 0, and restored afterwards; trial 1 as the zoo loads it
    exp = _experiment(tmp_path, "i2nac", PAPER_ENV, CONFIGS["i2nac"], trial_id=0, hyperparams={"beta": 0.5}, **stored)
    model, _ = exp.setup_experiment()
    assert (model.npg_learning_rate, model.beta) == (3e-3, 0.5) and exp.custom_hyperparams == {"beta": 0.5}
    capsys.readouterr()
    model, _ = _experiment(tmp_path, "i2nac", PAPER_ENV, CONFIGS["i2nac"], trial_id=1, **stored).setup_experiment()
    assert (model.npg_learning_rate, model.beta, model.lr_schedule(1.0)) == (2e-2, 1.0, 4e-6)
    assert zoo.TRIAL_ZERO_MESSAGE not in capsys.readouterr().out


@needs_zoo
def test_optimize_with_every_trial_pruned_exits_1_with_a_message(tmp_path):
    import optuna

    storage_file = tmp_path / "study.log"
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(storage_file)))
    study = optuna.create_study(study_name="all-pruned", storage=storage, direction="maximize")
    study.enqueue_trial({"npg_learning_rate": 10.0, "learning_rate": 1e-7, **DIVERGING_COMMON})
    proc = run_zoo(
        "train", "--algo", "inac", "--env", PAPER_ENV, "-conf", str(CONFIGS["inac"]), "-f", "logs",
        "-optimize", "--storage", str(storage_file), "--study-name", "all-pruned", "--n-trials", "1",
        "-n", "2000", "--n-evaluations", "1", "--eval-episodes", "1", "--no-optim-plots", "--num-threads", "1",
        "-params", "warmup_episodes:1", cwd=tmp_path, returncode=1,
    )  # fmt: skip
    assert "no trial of the study has completed" in proc.stderr and "Traceback" not in proc.stderr
    (trial,) = optuna.load_study(study_name="all-pruned", storage=storage).trials
    assert trial.state == optuna.trial.TrialState.PRUNED


@needs_zoo
def test_enjoy_runs_a_model_exported_from_the_engine(tmp_path):
    """A learner of the population engine, exported with Population.to_model, in the zoo's layout: enjoy runs it."""
    from sb3_i2nac.sweep.engine import LearnerSpec, Population

    population = Population([1e-3], [1e-2], [1e-4], [1e-3], LearnerSpec(warmup_episodes=1), seed=0, critic="implicit")
    population.run_episode()
    run = tmp_path / "logs" / "i2nac" / f"{PAPER_ENV}_1"
    run.mkdir(parents=True)
    population.to_model(0).save(run / f"{PAPER_ENV}.zip")
    proc = run_zoo(
        "enjoy", "--algo", "i2nac", "--env", PAPER_ENV, "-f", "logs", "--exp-id", "1", "--no-render", "-n", "1000",
        "--num-threads", "1", "--deterministic", cwd=tmp_path,
    )  # fmt: skip
    assert f"Loading logs/i2nac/{PAPER_ENV}_1/{PAPER_ENV}.zip" in proc.stdout
    assert "1 Episodes" in proc.stdout and "Mean episode length: 1000.00" in proc.stdout
