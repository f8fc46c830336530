"""Random numbers: a counter-based stream (SplitMix64) per learner, keyed by a 64-bit ``key``.

``random_bits(key, stream, counter)``; ``stream`` separates the initial parameters, the episode starts and
the action noise, so a learner's draws do not depend on how many others run beside it.
"""

from __future__ import annotations

import math

import numpy as np

from sb3_i2nac.kernels._compile import kernel

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2 ** -53

#: streams of a learner's key: initial parameters, episode starts, action noise, which initial weights are zero
STREAM_INIT, STREAM_RESET, STREAM_NOISE, STREAM_SPARSE = 1, 2, 3, 4


@kernel
def mix64(z):
    """SplitMix64's finaliser (Steele, Lea, Flood 2014): a bijection of uint64 with good avalanche."""
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@kernel
def random_bits(key, stream, counter):
    """64 random bits: element ``counter`` of sub-stream ``stream`` of the learner keyed ``key``."""
    base = mix64(np.uint64(key) ^ (np.uint64(stream) * _GOLDEN))
    return mix64(base + np.uint64(counter) * _GOLDEN)


@kernel
def uniform(key, stream, counter):
    """A float64 uniform on ``[0, 1)`` (53 random bits)."""
    return float(random_bits(key, stream, counter) >> _S11) * _TO_UNIT


@kernel
def standard_normal(key, stream, counter):
    """A standard normal (Box-Muller from the uniforms at counters ``2 counter`` and ``2 counter + 1``)."""
    u1 = (float(random_bits(key, stream, 2 * counter) >> _S11) + 1.0) * _TO_UNIT  # (0, 1]: log is finite
    u2 = float(random_bits(key, stream, 2 * counter + 1) >> _S11) * _TO_UNIT
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@kernel
def draw_action_noise(key, counter, gaussian, out):
    """The action noise of one sample: ``len(out)`` standard normals (Gaussian head) or one uniform (softmax),
    at noise counters ``counter .. counter + len(out) - 1``."""
    for j in range(out.shape[0]):
        if gaussian:
            out[j] = standard_normal(key, STREAM_NOISE, counter + j)
        else:
            out[j] = uniform(key, STREAM_NOISE, counter + j)
