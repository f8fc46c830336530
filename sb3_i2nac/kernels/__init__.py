"""The math of the paper, once: compiled per-learner kernels (numba, float64, no fast-math), one job a file.

Paper: R. Iwaki and M. Asada, "Implicit Incremental Natural Actor Critic", ICONIP 2017 (the README's
reference; derivations in ``docs/math.md``). Every equation is a small kernel over ONE learner's vectors, with
its equation number beside it:

- :mod:`~sb3_i2nac.kernels._compile`: how they are compiled and cached (the decorators, the cache folder)
- :mod:`~sb3_i2nac.kernels.rng`: the counter-based random streams
- :mod:`~sb3_i2nac.kernels.learner`: the equations and :func:`learner_step`, which composes them
- :mod:`~sb3_i2nac.kernels.basis`: the critic's Fourier basis and its running normaliser
- :mod:`~sb3_i2nac.kernels.network`: the policy network, ``psi`` by hand, sampling, initialisation
- :mod:`~sb3_i2nac.kernels.numpy_face`: the same kernels as numpy (g)ufuncs and row loops

Nothing here steps an environment. The drivers' entry points sit beside their drivers: the SB3 algorithm's
in :mod:`sb3_i2nac.i2nac_kernels`, the population engine's episode loop in :mod:`sb3_i2nac.sweep.engine_kernels`.
This package's namespace holds every kernel by name (``from sb3_i2nac import kernels as K; K.learner_step``).
"""

from sb3_i2nac.kernels._compile import CACHE_DIR, KERNEL_FILES, entry, hot, kernel, parallel, plain
from sb3_i2nac.kernels.basis import *  # noqa: F403
from sb3_i2nac.kernels.learner import *  # noqa: F403
from sb3_i2nac.kernels.learner import QUANTITIES
from sb3_i2nac.kernels.network import *  # noqa: F403
from sb3_i2nac.kernels.numpy_face import *  # noqa: F403
from sb3_i2nac.kernels.rng import *  # noqa: F403
from sb3_i2nac.kernels.rng import STREAM_INIT, STREAM_NOISE, STREAM_RESET

__all__ = ["CACHE_DIR", "KERNEL_FILES", "QUANTITIES", "STREAM_INIT", "STREAM_NOISE", "STREAM_RESET", "entry",
           "hot", "kernel", "parallel", "plain"]  # fmt: skip
