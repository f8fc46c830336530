"""The settings a population of learners shares: :class:`LearnerSpec`.

What :class:`~sb3_i2nac.sweep.engine.Population` takes as ``spec``, what a grid file's ``learner`` mapping
becomes (:meth:`~sb3_i2nac.sweep.grid.Grid.learner_spec`) and what :mod:`sb3_i2nac.convert` maps to the SB3
algorithm's keyword arguments; the SB3 driver checks its own shared arguments with it. Import it from here.
The class is defined in :mod:`sb3_i2nac.config` until the SB3 driver (``sb3_i2nac/i2nac.py``) and the
benchmark scripts import it from this module; then its definition moves here and ``config`` imports nothing of
``envs``.
"""

from __future__ import annotations

from sb3_i2nac.config import LearnerSpec

__all__ = ["LearnerSpec"]
