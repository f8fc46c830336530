"""The demo's code path on a tiny budget, and Population.to_model (a learner of the engine as an SB3 model)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from sb3_i2nac import I2NAC, INAC, demo
from sb3_i2nac.sweep.engine import LearnerSpec, Population


def test_demo_on_a_tiny_budget_writes_every_output(tmp_path):
    result = demo.main(
        ["--learners", "3", "--episodes", "3", "--warmup-episodes", "1", "--eval-episodes", "1", "--out", str(tmp_path)]
    )
    for name in ("learning_curves.png", "i2nac_pendulum.zip", "swing_up.gif", "evaluation.json", "rewards.npy"):
        assert (tmp_path / name).stat().st_size > 0, name
    rewards = np.load(tmp_path / "rewards.npy")
    assert rewards.shape == (3, 3) and np.isfinite(rewards).all()
    saved = json.loads((tmp_path / "evaluation.json").read_text())
    assert saved == json.loads(json.dumps(result))
    assert saved["setting"] == demo.RECOMMENDED and saved["learners"] == 3 and saved["diverged_learners"] == 0
    best = saved["best_learner"]
    assert saved["best_final_reward_per_step"] == pytest.approx(rewards[best, -1])  # last 10 % of 3 episodes: 1
    assert rewards[best, -1] == rewards[:, -1].max()
    model = I2NAC.load(tmp_path / "i2nac_pendulum.zip")
    assert model.num_timesteps == 3 * 1000 and model.episodes_completed == 3 and model.critic == "implicit"
    gif = Image.open(tmp_path / "swing_up.gif")
    # 12 s, every 2nd step (Pillow merges identical neighbours: a still pendulum within one tenth of a second)
    assert 1 < gif.n_frames <= 300 and gif.size == (200, 200 + 3 * demo.CAPTION_LINE_PX + 4)
    assert -1.0 <= saved["eval_avg_reward_per_step"] <= 1.0


def _trained_population(beta: float = 1e-3, alpha: float = 1e-3) -> Population:
    spec = LearnerSpec(warmup_episodes=1, episode_steps=200)
    population = Population([alpha, 1.0], [1e-2, 1e-2], [1e-4, 1e-4], [beta, 0.0], spec, seed=4, critic="implicit")
    for _ in range(3):
        population.run_episode()
    return population


def test_to_model_holds_the_learners_state_and_continues(tmp_path):
    population = _trained_population()
    model = population.to_model(0, verbose=0)
    assert isinstance(model, I2NAC) and model.beta == 1e-3 and model.critic == "implicit"
    assert (model.npg_learning_rate, model.critic_learning_rate, model.learning_rate) == (1e-3, 1e-2, 1e-4)
    np.testing.assert_array_equal(model.policy.theta.numpy(), population.theta[0])
    np.testing.assert_array_equal(model.policy.value_weights.numpy(), population.v[0])
    np.testing.assert_array_equal(model.npg_estimate, population.w[0])
    np.testing.assert_array_equal(model.actor_trace[0], population.e[0])
    assert model.noise_key == int(population.keys[0]) and model.noise_counter == 3 * 200 == model.num_timesteps
    assert model.episodes_completed == 3 and model.warmup_done
    path = tmp_path / "exported.zip"
    model.save(path)
    loaded = I2NAC.load(path, env=model.get_env())
    np.testing.assert_array_equal(loaded.policy.theta.numpy(), population.theta[0])
    theta = loaded.policy.theta.numpy().copy()
    loaded.learn(200, reset_num_timesteps=False)
    assert loaded.num_timesteps > 600 and not np.array_equal(loaded.policy.theta.numpy(), theta)


def test_to_model_of_an_ntd_learner_is_inac_and_a_diverged_one_refuses():
    population = _trained_population(beta=0.0, alpha=1e-3)
    assert isinstance(population.to_model(0), INAC)
    assert not population.active[1]  # NTD at alpha = 1 diverges at once
    with pytest.raises(ValueError, match="learner 1 diverged"):
        population.to_model(1)
    with pytest.raises(ValueError, match="learner must be in 0..1"):
        population.to_model(5)


# --- what a user of `make demo` reads: the defaults named, the compilation announced, a warning, a caption --------


def test_docstring_names_the_parsers_defaults():
    import re

    from sb3_i2nac import DEFAULTS

    defaults = demo.build_parser().parse_args([])
    named = dict(re.findall(r"\[--(learners|episodes) (\d+)\]", demo.__doc__))
    assert {key: int(value) for key, value in named.items()} == {"learners": 32, "episodes": 3000}
    assert (defaults.learners, defaults.episodes) == (32, 3000)
    assert defaults.warmup_episodes == DEFAULTS["warmup_episodes"] == 100
    assert "the first ``--warmup-episodes``, 100," in demo.__doc__


def test_warmup_warning():
    assert demo.warmup_warning(101, 100) is None and demo.warmup_warning(3, 1) is None
    assert demo.warmup_warning(100, 100) == (
        "warning: --episodes 100 is not more than --warmup-episodes 100: the policy is never updated (warm-up "
        "episodes only estimate w and the critic), so every learner keeps its initial policy"
    )
    assert demo.warmup_warning(50, 100).startswith("warning: --episodes 50 is not more than --warmup-episodes 100:")


class _Bar:
    """A stand-in for tqdm that records how it was made and what it was told."""

    made: list = []

    def __init__(self, capsys, **kwargs):
        self.kwargs, self.printed_before, self.updates = kwargs, capsys.readouterr().out, 0
        _Bar.made.append(self)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n):
        self.updates += n

    def set_postfix(self, **kwargs):
        pass


@pytest.mark.parametrize("cached", [False, True])
def test_compilation_announced_before_the_bar_that_starts_after_episode_1(tmp_path, monkeypatch, capsys, cached):
    import tqdm

    monkeypatch.setattr(demo, "kernels_cached", lambda: cached)
    monkeypatch.setattr(tqdm, "tqdm", lambda **kwargs: _Bar(capsys, **kwargs))
    _Bar.made.clear()
    argv = ["--learners", "2", "--episodes", "4", "--warmup-episodes", "1", "--eval-episodes", "1"]
    result = demo.main([*argv, "--out", str(tmp_path)])
    (bar,) = _Bar.made
    assert (demo.COMPILING in bar.printed_before) == (not cached)  # said before the bar, and only when compiling
    assert demo.COMPILING == "compiling the kernels (once per machine and version of the code, about 40 s) ..."
    assert (bar.kwargs["total"], bar.kwargs["initial"], bar.updates) == (4, 1, 3)  # episode 1 ran before it
    assert 0 <= result["first_episode_seconds"] <= result["train_seconds"]
    assert np.isfinite(np.load(tmp_path / "rewards.npy")).all()
    assert "warning" not in capsys.readouterr().err


def test_kernels_cached_reads_numbas_index(monkeypatch, tmp_path):
    from sb3_i2nac.sweep.engine_kernels import population_run

    _trained_population()  # the engine kernel has run in this process: numba saved it (or found it) on disk
    assert demo.kernels_cached() is True
    monkeypatch.setattr(population_run._cache._cache_file, "_index_path", str(tmp_path / "none.nbi"))
    assert demo.kernels_cached() is False


def test_a_run_within_the_warmup_warns(tmp_path, capsys):
    argv = ["--learners", "1", "--episodes", "2", "--warmup-episodes", "2", "--eval-episodes", "1"]
    result = demo.main([*argv, "--out", str(tmp_path)])
    assert demo.warmup_warning(2, 2) in capsys.readouterr().err
    assert result["episodes"] == result["warmup_episodes"] == 2


def test_gif_caption():
    lines = demo.caption_lines(["I2NAC, recommended setting", "best of 32 learners, 3000 episodes"], 100, 50, 0.934)
    assert lines[-1] == "t =  2.0 s   reward +0.93 (1 = upright, still)" and len(lines) == 3
    assert demo.caption_lines([], 7, 50, -0.5) == ["t =  0.1 s   reward -0.50 (1 = upright, still)"]
    frame = np.full((200, 200, 3), 90, dtype=np.uint8)
    image = np.asarray(demo.captioned(frame, lines))
    assert image.shape == (200 + 3 * demo.CAPTION_LINE_PX + 4, 200, 3)
    np.testing.assert_array_equal(image[:200], frame)  # the frame itself untouched, the caption under it
    band = image[200:].min(axis=2)
    for i in range(3):  # each line's strip holds dark text on white
        strip = band[2 + demo.CAPTION_LINE_PX * i : 2 + demo.CAPTION_LINE_PX * (i + 1)]
        assert strip.max() == 255 and strip.min() < 100, i
