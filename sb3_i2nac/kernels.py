"""The math of the paper, once: compiled per-learner kernels (numba, float64, no fast-math).

Paper: R. Iwaki and M. Asada, "Implicit Incremental Natural Actor Critic", ICONIP 2017 (the README's
reference; derivations in ``docs/math.md``). Every equation is a small kernel over ONE learner's vectors, with
its equation number beside it; :func:`learner_step` composes them in the paper's order (critic, traces, NPG
estimate, warm-up-gated policy step, divergence check before anything is applied). Both drivers call the same
kernels: the SB3 algorithm (:mod:`sb3_i2nac.i2nac`, one learner, ``n_envs`` rows) through :func:`sb3_act` /
:func:`sb3_update`, the population engine (:mod:`sb3_i2nac.sweep.engine`, K learners, ``prange``) through
:func:`population_run`. The public numpy API (:mod:`sb3_i2nac.updates`, :mod:`sb3_i2nac.fourier`,
:mod:`sb3_i2nac.policies`, :func:`envs.pendulum_step`) is a thin layer over these same functions.

Conventions: no kernel allocates inside its step loop (scratch is passed in, or allocated once per call);
reductions are plain sequential sums (no reassociation), so a learner's numbers depend on nothing but its own
inputs: not on K, the thread count or the machine's vector width.

Random numbers: a counter-based stream (SplitMix64) per learner, keyed by a 64-bit ``key``:
``random_bits(key, stream, counter)``; ``stream`` separates the initial parameters, the episode starts and
the action noise, so a learner's draws do not depend on how many others run beside it.

Compiled code is cached on disk (``cache=True``) in a folder named after a hash of this file, of
:mod:`envs.pendulum` (whose transition kernel is compiled into the engine) and of numba's version: numba
itself only watches the file of each top-level function, so an edit of an inlined kernel would otherwise
load stale machine code. ``SB3_I2NAC_CACHE_DIR`` (or ``NUMBA_CACHE_DIR``) moves the folder.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numba
import numpy as np
from numba import guvectorize, njit, prange, vectorize

from envs.pendulum import pendulum_reset, pendulum_transition


def _cache_dir() -> str:
    """The on-disk cache of this code's compiled kernels (see the module doc)."""
    import envs.pendulum

    digest = hashlib.sha256(f"numba {numba.__version__} numpy {np.__version__}".encode())
    for path in (Path(__file__), Path(envs.pendulum.__file__)):
        digest.update(path.read_bytes())
    base = os.environ.get("SB3_I2NAC_CACHE_DIR") or os.environ.get("NUMBA_CACHE_DIR")
    root = Path(base) if base else Path.home() / ".cache" / "sb3_i2nac"
    return str(root / f"kernels-{digest.hexdigest()[:16]}")


CACHE_DIR = _cache_dir()
# numba picks a function's cache locator when it is decorated: point it at our folder for our kernels only
_user_cache_dir = numba.config.CACHE_DIR
numba.config.CACHE_DIR = CACHE_DIR

#: a kernel: compiled, cached, inlined into its callers at numba's IR level (LLVM does not inline across
#: numba's separately compiled functions, and a call per equation per step costs more than the equation)
kernel = njit(cache=True, nogil=True, inline="always", error_model="numpy")
#: an entry point called from Python (a driver's step): compiled and cached, not inlined
entry = njit(cache=True, nogil=True, error_model="numpy")
#: a driver's step called from Python that allocates nothing: compiled without numba's reference counting
#: (``_nrt=False``), which costs an atomic incref/decref call per array a kernel inlined into it receives (half
#: of a learner step's time in a plain loop, measured; the parallel engine loop showed no such cost)
hot = njit(cache=True, nogil=True, error_model="numpy", _nrt=False)

# --- random numbers: SplitMix64, counter based -----------------------------------------------------------

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2 ** -53

#: streams of a learner's key: initial parameters, episode starts, action noise
STREAM_INIT, STREAM_RESET, STREAM_NOISE = 1, 2, 3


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


# --- section 2.2: traces, TD error, critic steps; section 3: the NPG estimate; Theorem 1 -------------------


@kernel
def trace_update(trace, features, gamma_lambda, out):
    """Accumulating eligibility trace, section 2.2: ``e_t = gamma lambda e_{t-1} + psi_t`` (and the critic's
    ``z_t = gamma lambda z_{t-1} + phi(s_t)``), into ``out``."""
    for j in range(out.shape[0]):
        out[j] = gamma_lambda * trace[j] + features[j]


@kernel
def axpy(x, a, y, out):
    """``out = x + a y``: every parameter step (TD(lambda) ``v + alpha_v delta z``, eq. 9's ``w + alpha eta
    (delta - w^T psi) e``, ``theta + alpha_theta w``)."""
    for j in range(out.shape[0]):
        out[j] = x[j] + a * y[j]


@kernel
def td_error(reward, value_next, value, gamma, nonterminal):
    """TD error, section 2.2: ``delta_t = r_t + gamma V(s_{t+1}) - V(s_t)``; ``nonterminal`` is 0 where
    ``s_{t+1}`` is terminal (a time-limit truncation bootstraps: 1)."""
    return reward + gamma * nonterminal * value_next - value


@kernel
def npg_step_size(alpha, eta, delta, w_psi):
    """The scalar of eq. (9): ``alpha eta_t (delta_t - w_t^T psi_t)``, the step along ``e_t``
    (``(I - beta e e^T / (1 + beta |e|^2)) e = eta e``, so eq. 9 is O(n); ``eta = 1`` is NTD's eq. 6)."""
    return alpha * eta * (delta - w_psi)


@kernel
def critic_scale(critic, alpha_v, phi_z, z_z):
    """The critic's effective step size (``updates.CRITICS`` order: 0 TD(lambda), 1 implicit, 2 normalised).

    0: ``alpha_v``; 1: implicit TD(lambda) ``alpha_v / max(1 + alpha_v phi^T z, 1)`` (Tamar et al. 2014; see
    docs/math.md); 2: normalised TD(lambda) ``alpha_v / (1 + alpha_v ||z||^2)``.
    """
    if critic == 1:
        return alpha_v / max(1.0 + alpha_v * phi_z, 1.0)
    if critic == 2:
        return alpha_v * (1.0 / (1.0 + alpha_v * z_z))
    return alpha_v


@kernel
def implicit_eta(e_e, beta):
    """Theorem 1's ``eta_t = 1 / (1 + beta ||e_t||^2)`` from ``||e_t||^2``; 1 for beta = 0 (NTD)."""
    return 1.0 / (1.0 + beta * e_e)


@kernel
def theorem1_norm(step, c, d):
    """``||I - step e psi^T||_2`` from ``c = ||e|| ||psi||``, ``d = e^T psi``: eq. (10) (eq. (11) with
    ``step = alpha eta``). ``max{1, sqrt(1 + (step^2 c^2 - 2 step d + step c sqrt(step^2 c^2 + 4 - 4 step d))/2)}``;
    valid for n >= 3. The inner root is real by Cauchy-Schwarz (``c >= |d|``)."""
    inner = max(step * step * c * c + 4.0 - 4.0 * step * d, 0.0)
    top = 1.0 + (step * step * c * c - 2.0 * step * d + step * c * math.sqrt(inner)) / 2.0
    return max(math.sqrt(max(top, 0.0)), 1.0)


@kernel
def fisher_update(mean, weight, rate, sample):
    """Running estimate of ``w^T F w = E[(psi^T w)^2]`` (F the Fisher matrix of the policy): an exponential
    mean of ``sample = (psi_t^T w_t)^2`` with rate ``rate`` and its weight ``1 - (1 - rate)^t`` (so that
    ``mean / weight`` is unbiased from the first step, as in Adam). Returns the new ``(mean, weight)``."""
    return (1.0 - rate) * mean + rate * sample, (1.0 - rate) * weight + rate


@kernel
def policy_step_size(policy_step, alpha_theta, fisher_mean, fisher_weight):
    """The scalar of the policy step ``theta += step w`` (``config.POLICY_STEPS`` order).

    0 ("natural", the paper): ``alpha_theta``. 1 ("kl"): ``alpha_theta / sqrt(w^T F w)`` with the running
    estimate of :func:`fisher_update`, so that ``psi^T (theta' - theta)``, the change of ``log pi(a|s)``, has
    RMS ``alpha_theta`` whatever the scale of ``w``: a step of KL ``alpha_theta^2 / 2`` (to second order).
    0 while the estimate is 0 (``w = 0``: no direction yet).
    """
    if policy_step == 1:
        if fisher_mean > 0.0:
            return alpha_theta / math.sqrt(fisher_mean / fisher_weight)
        return 0.0
    return alpha_theta


#: the learned quantities by divergence code (:func:`learner_step`'s return value; the engine's record)
QUANTITIES = ("w", "theta", "v")


@kernel
def is_diverged(sum_of_squares, threshold):
    """Divergence test on ``||x||^2``: ``not (||x|| <= threshold)``, so nan counts as diverged."""
    return not (math.sqrt(sum_of_squares) <= threshold)


@kernel
def dot(x, y):
    """``x . y`` with four interleaved partial sums, combined as ``(s0 + s1) + (s2 + s3)``: a fixed order on
    every machine (no reassociation by the compiler), four times the throughput of one running sum."""
    n = x.shape[0]
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    m = n - n % 4
    for j in range(0, m, 4):
        s0 += x[j] * y[j]
        s1 += x[j + 1] * y[j + 1]
        s2 += x[j + 2] * y[j + 2]
        s3 += x[j + 3] * y[j + 3]
    for j in range(m, n):
        s0 += x[j] * y[j]
    return (s0 + s1) + (s2 + s3)


@kernel
def learner_step(
    theta, w, v, e, z, phi, phi_next, psi, reward, nonterminal,
    gamma, lam, alpha, alpha_v, beta, alpha_theta, critic, warm, threshold, policy_step, fisher_rate, fisher,
    e_new, z_new, w_new, v_new, theta_new, deltas, stats,
):  # fmt: skip
    """One update of one learner from ``n`` samples (rows; ``n = n_envs`` in the SB3 driver, 1 in the engine).

    Per row i, from the SAME old parameters (section 2.2 and eqs. 6-9):

    - ``delta_i = r_i + gamma nonterminal_i v^T phi(s'_i) - v^T phi(s_i)``  (TD error)
    - ``z_i = gamma lambda z_i + phi(s_i)``, ``e_i = gamma lambda e_i + psi_i``  (accumulating traces)
    - critic ``v + s_i delta_i z_i`` with ``s_i = critic_scale(...)``
    - NPG estimate, eq. (9) in O(n): ``w + alpha eta_i (delta_i - w^T psi_i) e_i``, ``eta_i = 1/(1+beta|e_i|^2)``
      (eq. 8 solved by Sherman-Morrison; beta = 0 is NTD's eq. 6)

    and the new ``v``, ``w`` are the means over rows; then ``theta + step w_new`` if ``warm`` (the policy is
    frozen during warm-up), ``step`` by :func:`policy_step_size`: ``alpha_theta`` (``policy_step`` 0, the paper)
    or ``alpha_theta / sqrt(w^T F w)`` (1, "kl"), the Fisher estimate ``fisher = [mean, weight]`` updated with
    the rows' mean of ``(psi_i^T w_new)^2`` at every step, warm-up included. Divergence (non-finite, or an L2
    norm above ``threshold``) of ``w``, ``theta``, ``v`` is checked in that order BEFORE anything is written:
    on divergence nothing changes (parameters and traces keep their last finite values) and the quantity's
    code (0 w, 1 theta, 2 v) is returned with its norm in ``stats[4]``; otherwise everything is applied in
    place and -1 returned.

    ``deltas[i]`` gets row i's TD error; ``stats[0..3] +=`` sums over rows of delta, delta^2, eta and the
    critic step size, ``stats[5] +=`` the policy step size (for logging).
    """
    n = e.shape[0]
    num_p = w.shape[0]
    num_f = v.shape[0]
    gl = gamma * lam
    for i in range(n):
        zi = z_new[i]
        ei = e_new[i]
        # critic: TD error at the old v, trace z (TD(lambda)), the critic's step size
        trace_update(z[i], phi[i], gl, zi)
        delta = td_error(reward[i], dot(v, phi_next[i]), dot(v, phi[i]), gamma, nonterminal[i])
        deltas[i] = delta
        phi_z = dot(phi[i], zi) if critic == 1 else 0.0
        z_z = dot(zi, zi) if critic == 2 else 0.0
        scale = critic_scale(critic, alpha_v, phi_z, z_z)
        # actor trace e; eq. (9)'s eta and step along e (residual delta - w^T psi: eq. 1's regression)
        trace_update(e[i], psi[i], gl, ei)
        eta = implicit_eta(dot(ei, ei), beta)
        step_w = npg_step_size(alpha, eta, delta, dot(w, psi[i]))
        if i == 0:
            axpy(v, scale * delta, zi, v_new)
            axpy(w, step_w, ei, w_new)
        else:  # n_envs > 1: sum the rows' new values (divided by n below)
            for j in range(num_f):
                v_new[j] += v[j] + scale * delta * zi[j]
            for j in range(num_p):
                w_new[j] += w[j] + step_w * ei[j]
        stats[0] += delta
        stats[1] += delta * delta
        stats[2] += eta
        stats[3] += scale
    if n > 1:  # the mean over rows
        for j in range(num_f):
            v_new[j] /= n
        for j in range(num_p):
            w_new[j] /= n
    fisher_mean = fisher[0]
    fisher_weight = fisher[1]
    if policy_step == 1:
        sample = 0.0
        for i in range(n):
            w_psi = dot(w_new, psi[i])
            sample += w_psi * w_psi
        fisher_mean, fisher_weight = fisher_update(fisher_mean, fisher_weight, fisher_rate, sample / n)
    step_theta = policy_step_size(policy_step, alpha_theta, fisher_mean, fisher_weight) if warm else 0.0
    stats[5] += step_theta
    axpy(theta, step_theta, w_new, theta_new)  # the policy step, after warm-up
    # check before apply: w, theta, v (the order of the divergence record)
    w_w = dot(w_new, w_new)
    if is_diverged(w_w, threshold):
        stats[4] = math.sqrt(w_w)
        return 0
    t_t = dot(theta_new, theta_new)
    if is_diverged(t_t, threshold):
        stats[4] = math.sqrt(t_t)
        return 1
    v_v = dot(v_new, v_new)
    if is_diverged(v_v, threshold):
        stats[4] = math.sqrt(v_v)
        return 2
    for j in range(num_p):
        w[j] = w_new[j]
        theta[j] = theta_new[j]
    for j in range(num_f):
        v[j] = v_new[j]
    fisher[0] = fisher_mean
    fisher[1] = fisher_weight
    for i in range(n):
        for j in range(num_p):
            e[i, j] = e_new[i, j]
        for j in range(num_f):
            z[i, j] = z_new[i, j]
    return -1


# --- the Fourier basis (Konidaris, Osentoski & Thomas 2011) ------------------------------------------------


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


# --- the policy network: forward pass and psi = grad_theta log pi (eqs. 1-2) ------------------------------

#: hidden activations, by code (``policies.ACTIVATIONS`` order)
SIGMOID, TANH, RELU = 0, 1, 2


@kernel
def sigmoid(x):
    """Logistic function ``1 / (1 + exp(-x))`` (exp of a large ``-x`` is inf: the result 0, never nan)."""
    return 1.0 / (1.0 + math.exp(-x))


@kernel
def activate(activation, x):
    if activation == SIGMOID:
        return sigmoid(x)
    if activation == TANH:
        return math.tanh(x)
    return x if x > 0.0 else 0.0


@kernel
def activation_derivative(activation, y):
    """The activation's derivative in terms of its output ``y``."""
    if activation == SIGMOID:
        return y * (1.0 - y)
    if activation == TANH:
        return 1.0 - y * y
    return 1.0 if y > 0.0 else 0.0


@kernel
def dense_forward(theta, start, n_in, n_out, activation, hidden, acts, off):
    """One layer: ``acts[off + n_in + j] = act(W_j . acts[off : off + n_in] + b_j)`` (linear unless
    ``hidden``), with ``W`` (row-major ``(n_out, n_in)``) then ``b`` at ``theta[start:]``."""
    nxt = off + n_in
    bias = start + n_in * n_out
    for j in range(n_out):
        s = 0.0
        row = start + j * n_in
        for i in range(n_in):
            s += theta[row + i] * acts[off + i]
        o = s + theta[bias + j]
        acts[nxt + j] = activate(activation, o) if hidden else o


@kernel
def dense_backward(theta, start, n_in, n_out, activation, acts, off, grad, grad_next, psi, propagate):
    """One layer of the chain rule: ``d/db = grad``, ``d/dW = grad acts_in^T`` into ``psi``; if ``propagate``,
    ``grad`` becomes the gradient w.r.t. the layer's input pre-activations, ``(W^T grad) * act'(acts_in)``."""
    bias = start + n_in * n_out
    for j in range(n_out):
        g = grad[j]
        psi[bias + j] = g
        row = start + j * n_in
        for i in range(n_in):
            psi[row + i] = g * acts[off + i]
    if propagate:
        for i in range(n_in):
            s = 0.0
            for j in range(n_out):
                s += theta[start + j * n_in + i] * grad[j]
            grad_next[i] = s * activation_derivative(activation, acts[off + i])
        for i in range(n_in):
            grad[i] = grad_next[i]


@kernel
def is_paper_network(sizes):
    """The paper's network, (cos q, sin q, qdot) -> 10 -> [mu, sigma]: the layer kernels get its sizes as
    constants (the compiler unrolls their loops); any other network runs the same kernels with runtime sizes."""
    return sizes.shape[0] == 3 and sizes[0] == 3 and sizes[1] == 10 and sizes[2] == 2


@kernel
def mlp_forward(theta, sizes, activation, acts):
    """Forward pass of the flat-parameter MLP. ``acts`` holds every layer's input then the output
    pre-activations, concatenated (length ``sum(sizes)``); its first ``sizes[0]`` entries are the input.

    Layer ``l`` maps ``sizes[l]`` to ``sizes[l+1]`` units with ``W_l`` (row-major ``(out, in)``) then ``b_l``
    in ``theta``; hidden layers use ``activation``, the output is linear.
    """
    if is_paper_network(sizes):
        dense_forward(theta, 0, 3, 10, activation, True, acts, 0)
        dense_forward(theta, 40, 10, 2, activation, False, acts, 3)
        return
    n_layers = sizes.shape[0] - 1
    p = 0
    off = 0
    for layer in range(n_layers):
        n_in = sizes[layer]
        n_out = sizes[layer + 1]
        dense_forward(theta, p, n_in, n_out, activation, layer < n_layers - 1, acts, off)
        p += n_in * n_out + n_out
        off += n_in


@kernel
def mlp_backward(theta, sizes, activation, acts, grad, grad_next, psi):
    """``psi = d(scalar)/d theta`` from ``grad`` = d(scalar)/d output (first ``sizes[-1]`` entries; overwritten),
    by the chain rule through :func:`mlp_forward`'s ``acts``. ``grad_next``: scratch of ``max(sizes)``."""
    if is_paper_network(sizes):
        dense_backward(theta, 40, 10, 2, activation, acts, 3, grad, grad_next, psi, True)
        dense_backward(theta, 0, 3, 10, activation, acts, 0, grad, grad_next, psi, False)
        return
    n_layers = sizes.shape[0] - 1
    p_end = psi.shape[0]
    off_end = 0
    for layer in range(n_layers):
        off_end += sizes[layer]
    for layer in range(n_layers - 1, -1, -1):
        n_in = sizes[layer]
        n_out = sizes[layer + 1]
        start = p_end - n_out - n_in * n_out
        off = off_end - n_in
        dense_backward(theta, start, n_in, n_out, activation, acts, off, grad, grad_next, psi, layer > 0)
        p_end = start
        off_end = off


@kernel
def gaussian_head(o_mu, o_sigma, sigma0):
    """``(mean, std, unit)`` of one Gaussian action dimension: ``tanh(o_mu)``, ``sigmoid(o_sigma) + sigma0``."""
    unit = sigmoid(o_sigma)
    return math.tanh(o_mu), unit + sigma0, unit


@kernel
def softmax(units, probs):
    """``probs = softmax(units)`` (shifted by the maximum; ``probs`` may be longer than ``units``)."""
    n = units.shape[0]
    top = units[0]
    for j in range(1, n):
        top = max(top, units[j])
    total = 0.0
    for j in range(n):
        probs[j] = math.exp(units[j] - top)
        total += probs[j]
    for j in range(n):
        probs[j] = probs[j] / total


@kernel
def network_input(obs, angle_dims, other_dims, acts):
    """The network input in ``acts[:in]``: ``cos`` then ``sin`` of each angle dimension, then the others."""
    na = angle_dims.shape[0]
    for j in range(na):
        acts[j] = math.cos(obs[angle_dims[j]])
        acts[na + j] = math.sin(obs[angle_dims[j]])
    for j in range(other_dims.shape[0]):
        acts[2 * na + j] = obs[other_dims[j]]


@kernel
def policy_sample(theta, obs, noise, sizes, activation, gaussian, sigma0, angle_dims, other_dims,
                  acts, grad, grad_next, action, psi):  # fmt: skip
    """Sample an action of ``pi(.|s; theta)`` with the given noise and compute ``psi = grad_theta log pi``.

    Gaussian head (``gaussian``; output ``[o_mu, o_sigma]``): ``mu = tanh(o_mu)``, ``sigma = sigmoid(o_sigma)
    + sigma0``, ``a = mu + sigma noise``; ``d log pi / d o`` is Remark 1's ``psi_mu = (a - mu)/sigma^2`` and
    ``psi_sigma = ((a - mu)^2 - sigma^2)/sigma^3`` times ``tanh'`` and ``sigmoid'``. Softmax head: inverse-CDF
    sample with the uniform ``noise[0]`` (``a = #{i < n-1 : cdf_i <= u}``), ``d log pi / d o = onehot(a) - p``.
    Returns the sum of sigma over action dimensions (0 for softmax); ``action`` gets the sample (normalised
    range; the index as a float for softmax).
    """
    network_input(obs, angle_dims, other_dims, acts)
    mlp_forward(theta, sizes, activation, acts)
    n_out = sizes[sizes.shape[0] - 1]
    out = acts.shape[0] - n_out
    std_sum = 0.0
    if gaussian:
        dim = n_out // 2
        for j in range(dim):
            mean, std, unit = gaussian_head(acts[out + j], acts[out + dim + j], sigma0)
            a = mean + std * noise[j]
            action[j] = a
            diff = a - mean
            var = std * std
            grad[j] = diff / var * (1.0 - mean * mean)
            grad[dim + j] = (diff * diff - var) / (var * std) * unit * (1.0 - unit)
            std_sum += std
    else:
        softmax(acts[out:], grad)  # probabilities, then d log pi / d o in place
        cdf = 0.0
        index = 0
        for j in range(n_out - 1):
            cdf += grad[j]
            if cdf <= noise[0]:
                index += 1
        action[0] = float(index)
        for j in range(n_out):
            grad[j] = (1.0 if j == index else 0.0) - grad[j]
    mlp_backward(theta, sizes, activation, acts, grad, grad_next, psi)
    return std_sum


@kernel
def init_theta(key, sizes, init_scale, out):
    """Initial parameters: hidden weights ``U(-1/sqrt(fan_in), 1/sqrt(fan_in))`` (PyTorch's default), output
    weights that times ``init_scale``, biases zero; uniform ``i`` is element ``i`` of the key's init stream."""
    n_layers = sizes.shape[0] - 1
    p = 0
    for layer in range(n_layers):
        n_in = sizes[layer]
        n_out = sizes[layer + 1]
        bound = 1.0 / math.sqrt(n_in)
        scale = init_scale if layer == n_layers - 1 else 1.0
        for i in range(n_in * n_out):
            out[p + i] = (uniform(key, STREAM_INIT, p + i) * 2.0 - 1.0) * bound * scale
        for j in range(n_out):
            out[p + n_in * n_out + j] = 0.0
        p += n_in * n_out + n_out


# --- driver 1: the SB3 algorithm (one learner, n_envs rows) -----------------------------------------------


@kernel
def all_finite(x):
    """Whether every entry of the 1-D array ``x`` is finite."""
    for j in range(x.shape[0]):
        if not math.isfinite(x[j]):
            return False
    return True


#: sb3_update's return codes besides the divergence codes 0, 1, 2 and -1 (applied); sb3_act's error value
NONFINITE_OBS, NONFINITE_REWARD, NONFINITE_ACTION = -2, -3, -4.0


@hot
def sb3_act(theta, obs, key, counter, sizes, activation, gaussian, sigma0, angle_dims, other_dims,
            center, half_range, low, high, acts, grad, grad_next, noise, action, env_action, psi):  # fmt: skip
    """Noise, sample and psi for every env row of ``obs`` (noise counters from ``counter`` on, ``len(noise)``
    per row); ``env_action`` is the sample rescaled to the Box's bounds and clipped (the index for Discrete).
    Returns the sum of sigma over rows and action dimensions, or :data:`NONFINITE_ACTION` (< 0) if a row's
    action or psi is not finite (a policy with non-finite parameters): nothing is sent to the env then."""
    std_sum = 0.0
    per_row = noise.shape[0]
    for i in range(obs.shape[0]):
        draw_action_noise(key, counter + i * per_row, gaussian, noise)
        std_sum += policy_sample(
            theta, obs[i], noise, sizes, activation, gaussian, sigma0, angle_dims, other_dims,
            acts, grad, grad_next, action[i], psi[i],
        )  # fmt: skip
        for j in range(env_action.shape[1]):
            if gaussian:
                env_action[i, j] = min(max(center[j] + half_range[j] * action[i, j], low[j]), high[j])
            else:
                env_action[i, j] = action[i, j]
        if not (all_finite(action[i]) and all_finite(psi[i])):
            return NONFINITE_ACTION
    return std_sum


@hot
def sb3_update(obs, new_obs, next_obs, reward, nonterminal, starts, psi, theta, w, v, e, z,
               coefficients, low, inv_width, bounded, has_unbounded, count, mean, m2,
               gamma, lam, alpha, alpha_v, beta, alpha_theta, critic, warm, threshold,
               policy_step, fisher_rate, fisher,
               x01, cos_table, sin_table, phi, phi_next, e_new, z_new, w_new, v_new, theta_new,
               deltas, stats):  # fmt: skip
    """One env step's update of the SB3 learner: checks, trace reset, normaliser, features, :func:`learner_step`.

    ``new_obs`` (what the envs return, also after a reset) and ``next_obs`` (``s_{t+1}``: the true last
    observation where an episode ended) and ``reward`` are checked first: a non-finite one returns
    :data:`NONFINITE_OBS` / :data:`NONFINITE_REWARD` with nothing changed. Traces of rows that start an
    episode are zeroed; the running statistics take ``obs``; then ``phi(s)``, ``phi(s')`` and the step.
    """
    for i in range(obs.shape[0]):
        if not (all_finite(new_obs[i]) and all_finite(next_obs[i])):
            return NONFINITE_OBS
    if not all_finite(reward):
        return NONFINITE_REWARD
    n = obs.shape[0]
    for i in range(n):
        if starts[i]:
            for j in range(e.shape[1]):
                e[i, j] = 0.0
            for j in range(z.shape[1]):
                z[i, j] = 0.0
    if has_unbounded:
        for i in range(n):
            welford_update(obs[i], count, mean, m2)
    for i in range(n):
        fourier_normalize(obs[i], low, inv_width, bounded, has_unbounded, count, mean, m2, x01)
        fourier_features(x01, coefficients, cos_table, sin_table, phi[i])
        fourier_normalize(next_obs[i], low, inv_width, bounded, has_unbounded, count, mean, m2, x01)
        fourier_features(x01, coefficients, cos_table, sin_table, phi_next[i])
    return learner_step(
        theta, w, v, e, z, phi, phi_next, psi, reward, nonterminal,
        gamma, lam, alpha, alpha_v, beta, alpha_theta, critic, warm, threshold, policy_step, fisher_rate, fisher,
        e_new, z_new, w_new, v_new, theta_new, deltas, stats,
    )  # fmt: skip


# --- driver 2: the population engine (K learners on K paper pendulums, prange) ----------------------------


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def population_run(
    n_steps, reset, episode, counter, warm,
    theta, w, v, e, z, q, qdot, phi, fisher,
    alpha, alpha_v, alpha_theta, beta, critic, keys,
    active, diverged_episode, diverged_quantity, reward_sum,
    gamma, lam, threshold, policy_step, fisher_rate, sizes, activation, sigma0, angle_dims, other_dims,
    coefficients, low, inv_width, env,
):  # fmt: skip
    """``n_steps`` steps of every active learner (``prange`` over learners), each on its own pendulum.

    ``reset``: start an episode first (``q0 = pi (2u - 1)`` with ``u`` element ``episode`` of the learner's
    reset stream, ``qdot0 = 0``, traces zero). Step ``t`` (``counter`` on) draws its noise at noise counter
    ``t``; then the pendulum step (:func:`envs.pendulum.pendulum_transition`, never terminal) and
    :func:`learner_step`. A learner that diverges is frozen at once (``active`` false, episode and quantity
    recorded, nothing of the offending update applied). ``reward_sum`` gets each learner's summed reward.
    ``env``: the pendulum's constants (mass, length, gravity, friction, dt, max_speed, torque_scale);
    ``fisher``: each learner's ``[mean, weight]`` of :func:`fisher_update` (shape (K, 2)), used and updated
    with ``policy_step`` 1 ("kl").
    """
    k_total = theta.shape[0]
    num_p = theta.shape[1]
    num_f = v.shape[1]
    d = 2
    order = 0
    for i in range(coefficients.shape[0]):
        for j in range(d):
            order = max(order, coefficients[i, j])
    n_acts = 0
    widest = 0
    for s in sizes:
        n_acts += s
        widest = max(widest, s)
    bounded = np.ones(d, dtype=np.bool_)  # the paper's observation space is a box
    for k in prange(k_total):
        reward_sum[k] = 0.0
        if not active[k]:
            continue
        # scratch of this learner, allocated once per call (not per step)
        acts = np.empty(n_acts)
        grad = np.empty(widest)
        grad_next = np.empty(widest)
        noise = np.empty(1)
        action = np.empty(1)
        psi = np.empty((1, num_p))
        phi_next = np.empty((1, num_f))
        e_new = np.empty((1, num_p))
        z_new = np.empty((1, num_f))
        w_new = np.empty(num_p)
        v_new = np.empty(num_f)
        theta_new = np.empty(num_p)
        stats = np.zeros(6)
        delta = np.empty(1)
        reward = np.empty(1)
        nonterminal = np.ones(1)
        obs = np.empty(d)
        x01 = np.empty(d)
        cos_table = np.empty((d, order + 1))
        sin_table = np.empty((d, order + 1))
        unused = np.zeros(d)
        count = np.zeros(1)
        # this learner's rows, as views made once (not per step)
        theta_k = theta[k]
        w_k = w[k]
        v_k = v[k]
        e_k = e[k : k + 1]
        z_k = z[k : k + 1]
        phi_k = phi[k : k + 1]
        phi_row = phi[k]
        phi_next_row = phi_next[0]
        psi_row = psi[0]
        if reset:
            q[k], qdot[k] = pendulum_reset(uniform(keys[k], STREAM_RESET, episode))
            for j in range(num_p):
                e[k, j] = 0.0
            for j in range(num_f):
                z[k, j] = 0.0
            obs[0] = q[k]
            obs[1] = qdot[k]
            fourier_normalize(obs, low, inv_width, bounded, False, count, unused, unused, x01)
            fourier_features(x01, coefficients, cos_table, sin_table, phi_row)
        total = 0.0
        for t in range(n_steps):
            noise[0] = standard_normal(keys[k], STREAM_NOISE, counter + t)
            obs[0] = q[k]
            obs[1] = qdot[k]
            policy_sample(
                theta_k, obs, noise, sizes, activation, True, sigma0, angle_dims, other_dims,
                acts, grad, grad_next, action, psi_row,
            )  # fmt: skip
            q_next, qdot_next, r = pendulum_transition(
                q[k], qdot[k], action[0], env[0], env[1], env[2], env[3], env[4], env[5], env[6]
            )
            obs[0] = q_next
            obs[1] = qdot_next
            fourier_normalize(obs, low, inv_width, bounded, False, count, unused, unused, x01)
            fourier_features(x01, coefficients, cos_table, sin_table, phi_next_row)
            reward[0] = r
            code = learner_step(
                theta_k, w_k, v_k, e_k, z_k, phi_k, phi_next, psi, reward, nonterminal,
                gamma, lam, alpha[k], alpha_v[k], beta[k], alpha_theta[k], critic[k], warm, threshold,
                policy_step, fisher_rate, fisher[k], e_new, z_new, w_new, v_new, theta_new, delta, stats,
            )  # fmt: skip
            if code >= 0:
                active[k] = False
                diverged_episode[k] = episode
                diverged_quantity[k] = code
                break
            total += r
            q[k] = q_next
            qdot[k] = qdot_next
            for j in range(num_f):
                phi_row[j] = phi_next_row[j]
        reward_sum[k] = total


# --- numpy's view of the same kernels: (g)ufuncs over any broadcast leading batch shape ---------------------
# What sb3_i2nac.updates, .fourier and .policies wrap; compiled for float64 (cached like the kernels).


@guvectorize(["void(float64[:], float64[:], float64[:])"], "(n),(n)->()", cache=True)
def gu_dot(x, y, out):  # pragma: no cover - compiled
    out[0] = dot(x, y)


@guvectorize(["void(float64[:], float64[:], float64, float64[:])"], "(n),(n),()->(n)", cache=True)
def gu_trace_update(trace, features, gamma_lambda, out):  # pragma: no cover - compiled
    trace_update(trace, features, gamma_lambda, out)


@guvectorize(["void(float64[:], float64, float64[:], float64[:])"], "(n),(),(n)->(n)", cache=True)
def gu_axpy(x, a, y, out):  # pragma: no cover - compiled
    axpy(x, a, y, out)


@vectorize(["float64(float64, float64, float64, float64, float64)"], cache=True)
def u_td_error(reward, value_next, value, gamma, nonterminal):  # pragma: no cover - compiled
    return td_error(reward, value_next, value, gamma, nonterminal)


@vectorize(["float64(int64, float64, float64, float64)"], cache=True)
def u_critic_scale(critic, alpha_v, phi_z, z_z):  # pragma: no cover - compiled
    return critic_scale(critic, alpha_v, phi_z, z_z)


@vectorize(["float64(float64, float64)"], cache=True)
def u_implicit_eta(e_e, beta):  # pragma: no cover - compiled
    return implicit_eta(e_e, beta)


@vectorize(["float64(float64, float64, float64, float64)"], cache=True)
def u_npg_step_size(alpha, eta, delta, w_psi):  # pragma: no cover - compiled
    return npg_step_size(alpha, eta, delta, w_psi)


@vectorize(["float64(float64, float64, float64)"], cache=True)
def u_theorem1_norm(step, c, d):  # pragma: no cover - compiled
    return theorem1_norm(step, c, d)


@vectorize(["boolean(float64, float64)"], cache=True)
def u_is_diverged(sum_of_squares, threshold):  # pragma: no cover - compiled
    return is_diverged(sum_of_squares, threshold)


@entry
def fourier_rows(obs, coefficients, low, inv_width, bounded, has_unbounded, count, mean, m2, x01_out, phi_out):
    """Normalised inputs and Fourier features of every row of ``obs`` (``x01_out``, ``phi_out``)."""
    order = 0
    for i in range(coefficients.shape[0]):
        for j in range(coefficients.shape[1]):
            order = max(order, coefficients[i, j])
    cos_table = np.empty((obs.shape[1], order + 1))
    sin_table = np.empty((obs.shape[1], order + 1))
    for i in range(obs.shape[0]):
        fourier_normalize(obs[i], low, inv_width, bounded, has_unbounded, count, mean, m2, x01_out[i])
        fourier_features(x01_out[i], coefficients, cos_table, sin_table, phi_out[i])


@entry
def welford_rows(obs, count, mean, m2):
    for i in range(obs.shape[0]):
        welford_update(obs[i], count, mean, m2)


@entry
def policy_rows(theta, obs, noise, sizes, activation, gaussian, sigma0, angle_dims, other_dims, action, psi, acts_out):
    """:func:`policy_sample` for every row (``theta``: one row per sample); ``acts_out`` keeps each row's
    layer inputs and output pre-activations (for the distribution's parameters)."""
    widest = 0
    for size in sizes:
        widest = max(widest, size)
    grad = np.empty(widest)
    grad_next = np.empty(widest)
    for i in range(obs.shape[0]):
        policy_sample(
            theta[i], obs[i], noise[i], sizes, activation, gaussian, sigma0, angle_dims, other_dims,
            acts_out[i], grad, grad_next, action[i], psi[i],
        )  # fmt: skip


@entry
def distribution_rows(theta, obs, sizes, activation, gaussian, sigma0, angle_dims, other_dims, acts, params):
    """The action distribution of every row: ``[mean, std, unit]`` per action dimension (Gaussian) or the
    probabilities (softmax); ``acts``: each row's layer inputs and output pre-activations."""
    n_out = sizes[sizes.shape[0] - 1]
    for i in range(obs.shape[0]):
        network_input(obs[i], angle_dims, other_dims, acts[i])
        mlp_forward(theta[i], sizes, activation, acts[i])
        out = acts.shape[1] - n_out
        if gaussian:
            dim = n_out // 2
            for j in range(dim):
                params[i, j], params[i, dim + j], params[i, 2 * dim + j] = gaussian_head(
                    acts[i, out + j], acts[i, out + dim + j], sigma0
                )
        else:
            softmax(acts[i, out:], params[i])


@entry
def mlp_forward_rows(theta, sizes, activation, acts):
    for i in range(acts.shape[0]):
        mlp_forward(theta[i], sizes, activation, acts[i])


@entry
def mlp_backward_rows(theta, sizes, activation, acts, grad, psi):
    widest = 0
    for size in sizes:
        widest = max(widest, size)
    grad_next = np.empty(widest)
    for i in range(acts.shape[0]):
        mlp_backward(theta[i], sizes, activation, acts[i], grad[i], grad_next, psi[i])


@entry
def init_theta_rows(keys, sizes, init_scale, out):
    for i in range(keys.shape[0]):
        init_theta(keys[i], sizes, init_scale, out[i])


@entry
def action_noise_rows(keys, counters, gaussian, out):
    for i in range(keys.shape[0]):
        draw_action_noise(keys[i], counters[i], gaussian, out[i])


@entry
def uniform_rows(keys, stream, counters, out):
    for i in range(keys.shape[0]):
        out[i] = uniform(keys[i], stream, counters[i])


numba.config.CACHE_DIR = _user_cache_dir
