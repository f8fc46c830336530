"""The critic's basis: the Fourier features (Konidaris, Osentoski & Thomas 2011) of an observation mapped to
``[0, 1]^d``, and the running statistics (Welford) of its unbounded dimensions."""

from __future__ import annotations

import math

from sb3_i2nac.kernels._compile import kernel


@kernel
def welford_update(obs, count, mean, m2):
    """Running mean / variance of unbounded observation dimensions (Welford), one observation ``obs``."""
    count[0] += 1.0
    for j in range(obs.shape[0]):
        diff = obs[j] - mean[j]
        mean[j] += diff / count[0]
        m2[j] += diff * (obs[j] - mean[j])


@kernel
def fourier_normalize(obs, low, inv_width, bounded, has_unbounded, count, mean, m2, out):
    """Map one observation to ``[0, 1]^d``: bounded dimensions linearly (clipped), unbounded ones by the
    running statistics, ``(1 + tanh((s - mean) / (2 std))) / 2``."""
    n = count[0]
    for j in range(obs.shape[0]):
        if bounded[j] or not has_unbounded:
            out[j] = min(max((obs[j] - low[j]) * inv_width[j], 0.0), 1.0)
        else:
            std = math.sqrt(m2[j] / n + 1e-8) if n > 1 else 1.0
            out[j] = 0.5 * (1.0 + math.tanh((obs[j] - mean[j]) / (2.0 * std)))


@kernel
def fourier_features(x01, coefficients, cos_table, sin_table, out):
    """``phi_i(x) = cos(pi c_i . x)`` for every coefficient row ``c_i`` (integers ``0..order``).

    Trig calls: two per dimension. ``cos(pi k x_j)`` and ``sin(pi k x_j)`` for ``k = 0..order`` come from
    the angle-addition recurrence, and each feature is the product of its dimensions' unit complex numbers
    (``cos(a + b) = cos a cos b - sin a sin b``). Tables: shape ``(d, order + 1)``.
    """
    d = x01.shape[0]
    order = cos_table.shape[1] - 1
    for j in range(d):
        c1 = math.cos(math.pi * x01[j])
        s1 = math.sin(math.pi * x01[j])
        cos_table[j, 0] = 1.0
        sin_table[j, 0] = 0.0
        for k in range(1, order + 1):
            cos_table[j, k] = cos_table[j, k - 1] * c1 - sin_table[j, k - 1] * s1
            sin_table[j, k] = sin_table[j, k - 1] * c1 + cos_table[j, k - 1] * s1
    if d == 2 and coefficients.shape[0] == (order + 1) * (order + 1):
        # the full 2-D basis (fourier_coefficients' lexicographic order): an outer product of the two tables
        for a in range(order + 1):
            for b in range(order + 1):
                out[a * (order + 1) + b] = cos_table[0, a] * cos_table[1, b] - sin_table[0, a] * sin_table[1, b]
        return
    for i in range(coefficients.shape[0]):
        re = 1.0
        im = 0.0
        for j in range(d):
            k = coefficients[i, j]
            if k != 0:
                ck = cos_table[j, k]
                sk = sin_table[j, k]
                re, im = re * ck - im * sk, im * ck + re * sk
        out[i] = re
