"""The paper's learner gives the numbers it gave before the deep options existed, bit for bit.

``tests/data/paper_learner_reference.json`` was written by ``tests/data/paper_learner_reference.py`` at commit
cb2dac6 (the last commit before the kernels became a package and gained the critic network, the normalisers,
ObGD and the damped kl step): four episodes of an engine population (NTD and I2NAC, every critic of that
commit, the natural and kl policy steps) and an SB3 I2NAC run on the paper's pendulum. The kl runs there were
undamped: this file runs them with ``fisher_damping=0``, which must give the same numbers.
"""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def now() -> dict:
    return runpy.run_path(str(DATA / "paper_learner_reference.py"))["reference"]()


@pytest.fixture(scope="module")
def then() -> dict:
    return json.loads((DATA / "paper_learner_reference.json").read_text())


@pytest.mark.parametrize("run", ["engine_natural", "engine_kl", "sb3"])
def test_the_paper_learner_is_unchanged(now: dict, then: dict, run: str) -> None:
    assert set(now[run]) == set(then[run])
    for key, value in then[run].items():
        np.testing.assert_array_equal(np.array(now[run][key]), np.array(value), err_msg=f"{run}: {key}")
