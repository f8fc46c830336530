"""sb3_i2nac.convert: the one mapping from a population's settings to the SB3 algorithm's keyword arguments.
Exporting a learner and continuing it as a model: tests/test_demo.py, tests/test_engine.py, tests/test_zoo.py."""

from __future__ import annotations

import dataclasses
import inspect

from sb3_i2nac.config import Ramp
from sb3_i2nac.convert import OTHER_SETTINGS, SHARED_KWARGS, model_kwargs
from sb3_i2nac.sweep.spec import LearnerSpec


def test_every_learner_setting_is_mapped_once():
    """A field added to LearnerSpec fails here until the conversion says what it becomes in the model."""
    fields = {f.name for f in dataclasses.fields(LearnerSpec)}
    assert set(SHARED_KWARGS) | set(OTHER_SETTINGS) == fields
    assert not set(SHARED_KWARGS) & set(OTHER_SETTINGS)


def test_the_keyword_arguments_are_the_algorithms():
    from sb3_i2nac.i2nac import I2NAC

    spec = LearnerSpec(gamma=0.9, warmup_episodes=3, policy_step="kl", policy_kwargs={"init_scale": 0.5})
    kwargs = model_kwargs(spec, 1e-2, 2e-3, 1e-4, 5e-2, "implicit")
    arguments = set(inspect.signature(I2NAC.__init__).parameters)  # INAC: I2NAC's, less beta
    assert set(kwargs) <= arguments
    assert {k: kwargs[k] for k in ("gamma", "warmup_episodes", "policy_step", "policy_kwargs")} == {
        "gamma": 0.9,
        "warmup_episodes": 3,
        "policy_step": "kl",
        "policy_kwargs": {"init_scale": 0.5},
    }
    assert (kwargs["npg_learning_rate"], kwargs["critic_learning_rate"], kwargs["learning_rate"]) == (1e-2, 2e-3, 1e-4)
    assert (kwargs["beta"], kwargs["critic"]) == (5e-2, "implicit")
    ntd = model_kwargs(LearnerSpec(), 1e-2, 2e-3, 1e-4, 0.0, "td")
    assert "beta" not in ntd and ntd["policy_kwargs"] is None
    assert set(ntd) <= arguments
    ramped = model_kwargs(LearnerSpec(alpha_theta_growth=4.0, growth_episodes=10), 1e-2, 2e-3, 1e-4, 0.0, "td")
    assert ramped["learning_rate"] == Ramp(1e-4, 1e-4 * 4.0)
