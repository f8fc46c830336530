"""The observation's running statistics (Welford) and what is made of them — the standardised observation
the networks take, and the critic's Fourier features (Konidaris, Osentoski & Thomas 2011) of the observation
mapped to ``[0, 1]^d`` — and the running scale of the discounted return that rewards are divided by."""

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
def running_std(m2_j, n):
    """The running standard deviation of one dimension from Welford's ``M2`` and count ``n`` (population
    variance, ``+ 1e-8``), 1 before two samples: the one formula every normaliser uses."""
    return math.sqrt(m2_j / n + 1e-8) if n > 1 else 1.0


@kernel
def standardize(obs, dims, count, mean, m2, out, offset):
    """``out[offset + j] = (obs[dims[j]] - mean) / std`` of each listed dimension (:func:`running_std`):
    the networks' observation normalisation (unclipped)."""
    n = count[0]
    for j in range(dims.shape[0]):
        d = dims[j]
        out[offset + j] = (obs[d] - mean[d]) / running_std(m2[d], n)


@kernel
def scale_rewards(reward, nonterminal, gamma, trace, stats, out):
    """Rewards divided by the running standard deviation of the discounted return (as gymnasium's
    ``NormalizeReward`` and Stream AC(lambda) do): per row ``u = gamma u nonterminal + r`` (the trace restarts
    where an episode terminated), ``u`` enters the running statistics ``stats = [count, mean, M2]``, then
    ``out = r / std(u)`` (no centring)."""
    for i in range(reward.shape[0]):
        trace[i] = gamma * trace[i] * nonterminal[i] + reward[i]
        stats[0] += 1.0
        diff = trace[i] - stats[1]
        stats[1] += diff / stats[0]
        stats[2] += diff * (trace[i] - stats[1])
    for i in range(reward.shape[0]):
        out[i] = reward[i] / running_std(stats[2], stats[0])


@kernel
def fourier_normalize(obs, low, inv_width, bounded, has_unbounded, count, mean, m2, out):
    """Map one observation to ``[0, 1]^d``: bounded dimensions linearly (clipped), unbounded ones by the
    running statistics, ``(1 + tanh((s - mean) / (2 std))) / 2``."""
    n = count[0]
    for j in range(obs.shape[0]):
        if bounded[j] or not has_unbounded:
            out[j] = min(max((obs[j] - low[j]) * inv_width[j], 0.0), 1.0)
        else:
            out[j] = 0.5 * (1.0 + math.tanh((obs[j] - mean[j]) / (2.0 * running_std(m2[j], n))))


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
