"""The learner's equations (paper sections 2.2-4), each a small kernel over ONE learner's vectors, and
:func:`learner_step`, which composes them in the paper's order (critic, traces, NPG estimate, warm-up-gated
policy step, divergence check before anything is applied). Derivations: ``docs/math.md``.

Conventions: no kernel allocates inside its step loop (scratch is passed in); reductions are plain sequential
sums (no reassociation), so a learner's numbers depend on nothing but its own inputs: not on the number of
learners, the thread count or the machine's vector width.
"""

from __future__ import annotations

import math
from collections import namedtuple

from sb3_i2nac.config import QUANTITIES  # noqa: F401  (the names of learner_step's return codes)
from sb3_i2nac.kernels._compile import kernel

#: what a learner learns and keeps between steps: the policy's ``theta``, the NPG estimate ``w``, the critic's
#: ``v``, the traces ``e`` and ``z`` (one row per sample) and the "kl" step's running ``[w^T F w, weight]``
LearnerState = namedtuple("LearnerState", "theta w v e z fisher")
#: a learner's settings (paper symbols): gamma, lambda, alpha (the NPG estimate's step), alpha_v (the critic's),
#: beta (eq. 7; 0 is NTD), alpha_theta (the policy's), the critic step's code (``config.CRITICS``), the
#: divergence threshold, the policy step's code (``config.POLICY_STEPS``), the Fisher estimate's rate, the
#: critic's ObGD kappa, the "kl" step's damping mu, the "obgd" policy step's kappa
LearnerSettings = namedtuple(
    "LearnerSettings",
    "gamma lam alpha alpha_v beta alpha_theta critic threshold policy_step fisher_rate critic_kappa fisher_damping "
    "policy_kappa",
)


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
    """The critic's effective step size (``updates.CRITICS`` order: 0 TD(lambda), 1 implicit, 2 normalised;
    3, ObGD, is :func:`obgd_scale`).

    0: ``alpha_v``; 1: implicit TD(lambda) ``alpha_v / max(1 + alpha_v phi^T z, 1)`` (Tamar et al. 2014; see
    docs/math.md); 2: normalised TD(lambda) ``alpha_v / (1 + alpha_v ||z||^2)``. With a critic network,
    ``phi`` is the gradient of ``V(s)`` in its weights (the step of the critic linearised at ``v``).
    """
    if critic == 1:
        return alpha_v / max(1.0 + alpha_v * phi_z, 1.0)
    if critic == 2:
        return alpha_v * (1.0 / (1.0 + alpha_v * z_z))
    return alpha_v


@kernel
def obgd_scale(alpha_v, delta, z_l1, kappa):
    """ObGD's step size (Elsayed, Vasan & Mahmood 2024, "Streaming Deep RL Finally Works", their eq. for
    the overshooting bound): ``alpha_v / max(1, alpha_v kappa max(|delta|, 1) ||z||_1)``; critic code 3, and
    with the policy's ``alpha_theta``, ``e`` and ``policy_kappa`` the "obgd" policy step (code 2)."""
    return alpha_v / max(1.0, alpha_v * kappa * max(abs(delta), 1.0) * z_l1)


@kernel
def l1_norm(x):
    """``sum_j |x_j|`` in index order."""
    s = 0.0
    for j in range(x.shape[0]):
        s += abs(x[j])
    return s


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
def policy_step_size(policy_step, alpha_theta, fisher_mean, fisher_weight, damping_w_w):
    """The scalar of the policy step ``theta += step w`` (``config.POLICY_STEPS`` order).

    0 ("natural", the paper): ``alpha_theta``. 1 ("kl"): ``alpha_theta / sqrt(w^T F w + mu ||w||^2)`` with the
    running estimate of :func:`fisher_update` and ``damping_w_w = mu ||w||^2`` (Tikhonov damping of the
    Fisher matrix, ``F + mu I``), so that ``psi^T (theta' - theta)``, the change of ``log pi(a|s)``, has RMS at
    most ``alpha_theta`` whatever the scale of ``w`` (a step of KL ``alpha_theta^2 / 2`` to second order) and
    ``||theta' - theta|| <= alpha_theta / sqrt(mu)`` where ``F`` is nearly singular along ``w``.
    0 while both are 0 (``w = 0``: no direction yet).
    """
    if policy_step == 1:
        if fisher_mean > 0.0 or damping_w_w > 0.0:
            return alpha_theta / math.sqrt((fisher_mean / fisher_weight if fisher_mean > 0.0 else 0.0) + damping_w_w)
        return 0.0
    return alpha_theta


@kernel
def is_diverged(sum_of_squares, threshold):
    """Divergence test on ``||x||^2``: ``not (||x|| <= threshold)``, so nan counts as diverged, and an infinite
    ``||x||^2`` is diverged whatever the threshold (``inf`` included: a non-finite parameter is never kept)."""
    return not (sum_of_squares < math.inf and math.sqrt(sum_of_squares) <= threshold)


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


#: the fast path's margin below the threshold: a bound on ``||x_new||`` under ``(1 - SAFE_MARGIN) threshold`` proves
#: the general path's divergence test false (its rounding is below 1e-11 relative for any vector of < 1e4 x 4 entries)
SAFE_MARGIN = 1e-9
#: :func:`learner_step_one`'s answer when its bounds cannot exclude divergence (nothing written)
NOT_PROVEN = -9


@kernel
def learner_step_one(state, settings, warm, grad_v, value, value_next, psi, reward, nonterminal, deltas, stats):
    """:func:`learner_step` for one row and the "natural" or "obgd" policy step, in two passes per vector and in
    place: the same arithmetic for every value written (the same element formulas, the same step sizes from
    the same partial sums as :func:`dot` and :func:`l1_norm`), without the scratch copies.

    The general path writes ``w_new``, ``theta_new``, ``v_new`` into scratch to test their norms before any is
    kept. Here a first pass reads the old vectors only, for the step sizes and the norms ``||w||``, ``||theta||``,
    ``||v||``, ``||e_new||``, ``||z_new||``; the triangle inequality then bounds each new norm (``||w + s e_new||
    <= ||w|| + |s| ||e_new||``, and so on). If every bound is finite and under ``(1 - SAFE_MARGIN) threshold``,
    no new vector can fail the general path's test (every entry is then finite too), and a second pass writes
    them in place. Otherwise it writes nothing and returns :data:`NOT_PROVEN`: the general path decides."""
    theta, w, v, e, z, fisher = state
    # a namedtuple in the SB3 driver, a plain tuple in the engine
    gamma, lam, alpha, alpha_v, beta, alpha_theta, critic, threshold, policy_step = settings[:9]
    critic_kappa, policy_kappa = settings[10], settings[12]
    gl = gamma * lam
    ei, psi0, zi, gv = e[0], psi[0], z[0], grad_v[0]
    num_p = w.shape[0]
    num_f = v.shape[0]
    # pass 1, actor: e_new.e_new and w.psi (as dot: four lanes), ||e_new||_1 (as l1_norm: index order), w.w, theta.theta
    a0 = a1 = a2 = a3 = 0.0
    b0 = b1 = b2 = b3 = 0.0
    ww = 0.0
    tt = 0.0
    e_l1 = 0.0
    m = num_p - num_p % 4
    for j in range(0, m, 4):
        x0 = gl * ei[j] + psi0[j]
        x1 = gl * ei[j + 1] + psi0[j + 1]
        x2 = gl * ei[j + 2] + psi0[j + 2]
        x3 = gl * ei[j + 3] + psi0[j + 3]
        a0 += x0 * x0
        a1 += x1 * x1
        a2 += x2 * x2
        a3 += x3 * x3
        b0 += w[j] * psi0[j]
        b1 += w[j + 1] * psi0[j + 1]
        b2 += w[j + 2] * psi0[j + 2]
        b3 += w[j + 3] * psi0[j + 3]
        e_l1 += abs(x0)
        e_l1 += abs(x1)
        e_l1 += abs(x2)
        e_l1 += abs(x3)
        ww += w[j] * w[j] + w[j + 1] * w[j + 1] + w[j + 2] * w[j + 2] + w[j + 3] * w[j + 3]
        tt += theta[j] * theta[j] + theta[j + 1] * theta[j + 1]
        tt += theta[j + 2] * theta[j + 2] + theta[j + 3] * theta[j + 3]
    for j in range(m, num_p):
        x0 = gl * ei[j] + psi0[j]
        a0 += x0 * x0
        b0 += w[j] * psi0[j]
        e_l1 += abs(x0)
        ww += w[j] * w[j]
        tt += theta[j] * theta[j]
    e_e = (a0 + a1) + (a2 + a3)
    w_psi = (b0 + b1) + (b2 + b3)
    # pass 1, critic: z_new.z_new, grad_v.z_new (as dot), ||z_new||_1 (as l1_norm), v.v
    a0 = a1 = a2 = a3 = 0.0
    b0 = b1 = b2 = b3 = 0.0
    vv = 0.0
    z_l1 = 0.0
    m = num_f - num_f % 4
    for j in range(0, m, 4):
        x0 = gl * zi[j] + gv[j]
        x1 = gl * zi[j + 1] + gv[j + 1]
        x2 = gl * zi[j + 2] + gv[j + 2]
        x3 = gl * zi[j + 3] + gv[j + 3]
        a0 += x0 * x0
        a1 += x1 * x1
        a2 += x2 * x2
        a3 += x3 * x3
        b0 += gv[j] * x0
        b1 += gv[j + 1] * x1
        b2 += gv[j + 2] * x2
        b3 += gv[j + 3] * x3
        z_l1 += abs(x0)
        z_l1 += abs(x1)
        z_l1 += abs(x2)
        z_l1 += abs(x3)
        vv += v[j] * v[j] + v[j + 1] * v[j + 1] + v[j + 2] * v[j + 2] + v[j + 3] * v[j + 3]
    for j in range(m, num_f):
        x0 = gl * zi[j] + gv[j]
        a0 += x0 * x0
        b0 += gv[j] * x0
        z_l1 += abs(x0)
        vv += v[j] * v[j]
    z_z = (a0 + a1) + (a2 + a3)
    phi_z = (b0 + b1) + (b2 + b3)
    # the step sizes, as learner_step computes them
    delta = td_error(reward[0], value_next[0], value[0], gamma, nonterminal[0])
    if critic == 3:
        scale = obgd_scale(alpha_v, delta, z_l1, critic_kappa)
    else:
        scale = critic_scale(critic, alpha_v, phi_z if critic == 1 else 0.0, z_z if critic == 2 else 0.0)
    eta = implicit_eta(e_e, beta)
    step_w = npg_step_size(alpha, eta, delta, w_psi)
    step_v = scale * delta
    w_bound = math.sqrt(ww) + abs(step_w) * math.sqrt(e_e)
    if policy_step == 2:
        s_theta = obgd_scale(alpha_theta, delta, e_l1, policy_kappa) if warm else 0.0
        a_theta = s_theta * delta / 1
        t_bound = math.sqrt(tt) + abs(a_theta) * math.sqrt(e_e)
    else:
        s_theta = policy_step_size(policy_step, alpha_theta, fisher[0], fisher[1], 0.0) if warm else 0.0
        a_theta = s_theta
        t_bound = math.sqrt(tt) + abs(a_theta) * w_bound
    v_bound = math.sqrt(vv) + abs(step_v) * math.sqrt(z_z)
    limit = (1.0 - SAFE_MARGIN) * threshold
    if not (w_bound <= limit and t_bound <= limit and v_bound <= limit and w_bound < math.inf
            and t_bound < math.inf and v_bound < math.inf):  # fmt: skip
        return NOT_PROVEN
    # pass 2: in place, each value as the general path computes it
    if policy_step == 2:
        for j in range(num_p):
            x = gl * ei[j] + psi0[j]
            ei[j] = x
            w[j] = w[j] + step_w * x
            theta[j] = theta[j] + a_theta * x
    else:
        for j in range(num_p):
            x = gl * ei[j] + psi0[j]
            ei[j] = x
            y = w[j] + step_w * x
            w[j] = y
            theta[j] = theta[j] + a_theta * y
    for j in range(num_f):
        x = gl * zi[j] + gv[j]
        zi[j] = x
        v[j] = v[j] + step_v * x
    deltas[0] = delta
    stats[0] += delta
    stats[1] += delta * delta
    stats[2] += eta
    stats[3] += scale
    stats[5] += s_theta
    return -1


@kernel
def learner_step(state, settings, warm, grad_v, value, value_next, psi, reward, nonterminal, scratch, deltas, stats):
    """One update of one learner from ``n`` samples (rows; ``n = n_envs`` in the SB3 driver, 1 in the engine).

    ``state``: the learner's :class:`LearnerState` (updated in place), ``settings``: its
    :class:`LearnerSettings`, ``scratch``: ``(e_new, z_new, w_new, v_new, theta_new)`` shaped like ``e``, ``z``,
    ``w``, ``v``, ``theta``.

    Per row i, from the SAME old parameters (section 2.2 and eqs. 6-9):

    - ``delta_i = r_i + gamma nonterminal_i V(s'_i) - V(s_i)``  (TD error; the caller computes ``value_i =
      V(s_i)``, ``value_next_i = V(s'_i)`` and ``grad_v_i``, the gradient of ``V(s_i)`` in the critic's
      parameters ``v``: ``phi(s_i)`` for the paper's linear critic ``V = v^T phi``)
    - ``z_i = gamma lambda z_i + grad_v_i``, ``e_i = gamma lambda e_i + psi_i``  (accumulating traces)
    - critic ``v + s_i delta_i z_i`` with ``s_i = critic_scale(...)``
    - NPG estimate, eq. (9) in O(n): ``w + alpha eta_i (delta_i - w^T psi_i) e_i``, ``eta_i = 1/(1+beta|e_i|^2)``
      (eq. 8 solved by Sherman-Morrison; beta = 0 is NTD's eq. 6)

    and the new ``v``, ``w`` are the means over rows; then ``theta + step w_new`` if ``warm`` (the policy is
    frozen during warm-up), ``step`` by :func:`policy_step_size`: ``alpha_theta`` (``policy_step`` 0, the paper)
    or ``alpha_theta / sqrt(w^T F w)`` (1, "kl"); with ``policy_step`` 2 ("obgd", Stream AC(lambda)'s actor, not a
    natural step) the policy moves along the rows' traces instead, ``theta + mean_i s_i delta_i e_i`` with ObGD's
    ``s_i = obgd_scale(alpha_theta, delta_i, ||e_i||_1, policy_kappa)`` (``w`` is still estimated). The Fisher
    estimate ``fisher = [mean, weight]`` is updated with the rows' mean of ``(psi_i^T w_new)^2`` at every step,
    warm-up included. Divergence (non-finite, or an L2 norm above ``threshold``) of ``w``, ``theta``, ``v`` is
    checked in that order BEFORE anything is written:
    on divergence nothing changes (parameters and traces keep their last finite values) and the quantity's
    code (0 w, 1 theta, 2 v) is returned with its norm in ``stats[4]``; otherwise everything is applied in
    place and -1 returned.

    ``deltas[i]`` gets row i's TD error; ``stats[0..3] +=`` sums over rows of delta, delta^2, eta and the
    critic step size, ``stats[5] +=`` the policy step size (for logging).
    """
    # the fast path (one row, not the "kl" step: settings[8] is policy_step): proven within the threshold, in place
    if state[3].shape[0] == 1 and settings[8] != 1:
        if learner_step_one(state, settings, warm, grad_v, value, value_next, psi, reward, nonterminal, deltas,
                             stats) == -1:  # fmt: skip
            return -1
    return learner_step_rows(state, settings, warm, grad_v, value, value_next, psi, reward, nonterminal, scratch,
                             deltas, stats)  # fmt: skip


@kernel
def learner_step_rows(state, settings, warm, grad_v, value, value_next, psi, reward, nonterminal, scratch, deltas,
                      stats):  # fmt: skip
    """:func:`learner_step` for any number of rows and every policy step: the new vectors written into
    ``scratch`` and their norms tested before any is kept (the general path; :func:`learner_step_one` is the
    in-place one for a single row)."""
    theta, w, v, e, z, fisher = state
    (
        gamma,
        lam,
        alpha,
        alpha_v,
        beta,
        alpha_theta,
        critic,
        threshold,
        policy_step,
        fisher_rate,
        critic_kappa,
        fisher_damping,
        policy_kappa,
    ) = settings
    e_new, z_new, w_new, v_new, theta_new = scratch
    n = e.shape[0]
    num_p = w.shape[0]
    num_f = v.shape[0]
    gl = gamma * lam
    for i in range(n):
        zi = z_new[i]
        ei = e_new[i]
        # critic: TD error at the old v, trace z (TD(lambda)), the critic's step size
        trace_update(z[i], grad_v[i], gl, zi)
        delta = td_error(reward[i], value_next[i], value[i], gamma, nonterminal[i])
        deltas[i] = delta
        phi_z = dot(grad_v[i], zi) if critic == 1 else 0.0
        z_z = dot(zi, zi) if critic == 2 else 0.0
        if critic == 3:
            scale = obgd_scale(alpha_v, delta, l1_norm(zi), critic_kappa)
        else:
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
    w_w = dot(w_new, w_new)
    damping_w_w = fisher_damping * w_w if policy_step == 1 else 0.0
    step_theta = policy_step_size(policy_step, alpha_theta, fisher_mean, fisher_weight, damping_w_w) if warm else 0.0
    if policy_step == 2:  # along the traces, ObGD's bound per row (the mean over rows)
        for j in range(num_p):
            theta_new[j] = theta[j]
        if warm:
            for i in range(n):
                s_i = obgd_scale(alpha_theta, deltas[i], l1_norm(e_new[i]), policy_kappa)
                stats[5] += s_i / n
                a_i = s_i * deltas[i] / n
                ei = e_new[i]
                for j in range(num_p):
                    theta_new[j] += a_i * ei[j]
    else:
        stats[5] += step_theta
        axpy(theta, step_theta, w_new, theta_new)  # the policy step, after warm-up
    # check before apply: w, theta, v (the order of the divergence record)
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


@kernel
def all_finite(x):
    """Whether every entry of the 1-D array ``x`` is finite."""
    for j in range(x.shape[0]):
        if not math.isfinite(x[j]):
            return False
    return True
