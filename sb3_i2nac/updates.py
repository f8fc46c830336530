"""The update rules of the incremental natural actor-critic family, written once.

Paper: R. Iwaki and M. Asada, "Implicit Incremental Natural Actor Critic", ICONIP 2017
(https://openreview.net/forum?id=Ehe6wCFNML); derivations in ``docs/math.md``.
Every function is pure (it returns new arrays, it never writes into its arguments) and works on numpy arrays
(float64) with any leading batch shape: vectors have shape ``(*batch, n)``, per-sample scalars (TD error,
step sizes given per learner) shape ``batch`` or are Python floats. Each is a thin wrapper over the compiled
kernel of :mod:`sb3_i2nac.kernels` that the SB3 driver and the population engine run at every step
(:func:`sb3_i2nac.kernels.learner_step` composes them), so "use the update rules in your own loop" computes
what the drivers compute.

Symbols (paper -> argument): alpha -> ``alpha`` (NPG-estimate step size), beta -> ``beta`` (implicit
regulariser, beta >= alpha), alpha_v -> ``alpha_v``, gamma -> ``gamma``, lambda -> ``lam``,
e_t -> ``e`` (actor trace), z_t -> ``z`` (critic trace), psi_t -> ``psi`` (compatible features
grad log pi), delta_t -> ``delta``, w_t -> ``w`` (NPG estimate), v -> ``v`` (critic weights),
phi_t -> ``phi`` (critic features phi(s_t)).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from sb3_i2nac import config as C
from sb3_i2nac import kernels as K

Array = Any  # numpy.ndarray (or anything np.asarray takes)


def _f64(x: Any) -> Any:
    return np.asarray(x, dtype=np.float64)


class DivergenceError(ValueError):
    """Learning diverged: a learned quantity became non-finite or exceeded the divergence threshold.

    A subclass of :class:`ValueError`, so hyperparameter tuners (Optuna through rl-zoo3) prune the trial
    instead of crashing. The model that raised it keeps the last finite parameters.

    :param quantity: which quantity diverged ("w", "theta" or "v")
    :param step: the environment step (``num_timesteps``) at which it was detected
    :param episode: the number of episodes completed when it was detected
    :param value: the offending norm (``nan``/``inf`` for a non-finite quantity)
    """

    def __init__(self, quantity: str, step: int, episode: int, value: float, threshold: float) -> None:
        self.quantity = quantity
        self.step = step
        self.episode = episode
        self.value = value
        self.threshold = threshold
        super().__init__(
            f"learning diverged: ||{quantity}|| = {value:.4g} (non-finite or above divergence_threshold="
            f"{threshold:.4g}) at step {step}, episode {episode}; the model keeps the last finite parameters"
        )


def dot(x: Array, y: Array) -> Array:
    """Inner product over the last axis, batched: shape ``batch``."""
    return K.gu_dot(_f64(x), _f64(y))


def trace_update(trace: Array, features: Array, gamma: Any, lam: Any) -> Array:
    """Accumulating eligibility trace, section 2.2: ``e_t = gamma * lambda * e_{t-1} + psi_t``.

    The same rule gives the critic trace ``z_t = gamma * lambda * z_{t-1} + phi(s_t)`` of TD(lambda).
    """
    return K.gu_trace_update(_f64(trace), _f64(features), _f64(gamma) * _f64(lam))


def td_error(reward: Array, value_next: Array, value: Array, gamma: Any, nonterminal: Array) -> Array:
    """TD error, section 2.2: ``delta_t = r_t + gamma * V(s_{t+1}) - V(s_t)``.

    ``nonterminal`` is 0 where ``s_{t+1}`` is terminal (no bootstrap), 1 otherwise (including time-limit
    truncation, where ``value_next`` is the value of the true last observation).
    """
    return K.u_td_error(_f64(reward), _f64(value_next), _f64(value), _f64(gamma), _f64(nonterminal))


def td_lambda_update(v: Array, z: Array, delta: Array, alpha_v: Any) -> Array:
    """Linear TD(lambda) critic step: ``v_{t+1} = v_t + alpha_v * delta_t * z_t``."""
    return K.gu_axpy(_f64(v), _f64(alpha_v) * _f64(delta), _f64(z))


#: the critic steps by name: ``I2NAC(critic=...)``, grid files' ``critic:``; the engine's codes index this tuple
CRITICS = C.CRITICS  # the critic steps' names (sb3_i2nac.config)


def implicit_td_scale(z: Array, phi: Array, alpha_v: Any) -> Array:
    """The step size of implicit TD(lambda): ``alpha_v / max(1 + alpha_v phi_t^T z_t, 1)``, shape ``batch``.

    See :func:`implicit_td_lambda_update` for the derivation and for why the denominator is kept >= 1.
    """
    return K.u_critic_scale(CRITICS.index("implicit"), _f64(alpha_v), dot(phi, z), 0.0)


def implicit_td_lambda_update(v: Array, z: Array, phi: Array, delta: Array, alpha_v: Any) -> Array:
    """Implicit TD(lambda) critic step (Tamar, Toulis, Mannor, Airoldi 2014, the paper's ref. [21]).

    ``v_{t+1} = v_t + alpha_v delta_t / max(1, 1 + alpha_v phi_t^T z_t) * z_t``: the V(s_t) term of the TD error
    taken at the new weights, solved in O(n) (Sherman-Morrison), the denominator clipped to >= 1 where an
    accumulating trace makes ``phi^T z < 0`` (there: the explicit TD(lambda) step). Derivation and the reason
    for the clip: ``docs/math.md``, "Implicit TD(lambda)".

    :param v: critic weights v_t, shape ``(*batch, n)``
    :param z: critic trace z_t (already including phi_t), shape ``(*batch, n)``
    :param phi: features phi_t = phi(s_t), shape ``(*batch, n)``
    :param delta: TD error delta_t at ``v_t`` (:func:`td_error`), shape ``batch``
    :param alpha_v: step size (float or shape ``batch``), alpha_v >= 0
    """
    return td_lambda_update(v, z, delta, implicit_td_scale(z, phi, alpha_v))


def normalized_td_scale(z: Array, alpha_v: Any) -> Array:
    """The step size of normalised TD(lambda): ``alpha_v / (1 + alpha_v ||z_t||^2)``, shape ``batch``."""
    return K.u_critic_scale(CRITICS.index("normalized"), _f64(alpha_v), 0.0, dot(z, z))


def normalized_td_lambda_update(v: Array, z: Array, delta: Array, alpha_v: Any) -> Array:
    """Normalised TD(lambda) critic step: ``v_{t+1} = v_t + alpha_v delta_t z_t / (1 + alpha_v ||z_t||^2)``.

    The critic's analogue of I2NAC's eqs. (7)-(9) with beta = alpha = alpha_v: the solution of the implicit
    (proximal) equation ``(I + alpha_v z z^T) v_{t+1} = (I + alpha_v z z^T) v_t + alpha_v delta_t z_t``, whose
    matrix is positive definite (always well defined). Its step is in ``(0, alpha_v]`` and shrinks as the
    trace grows; ``delta_t`` is :func:`td_error` at ``v_t``.
    """
    return td_lambda_update(v, z, delta, normalized_td_scale(z, alpha_v))


def obgd_scale(z: Array, delta: Array, alpha_v: Any, kappa: Any = C.DEFAULTS["critic_kappa"]) -> Array:
    """ObGD's step size (Elsayed et al. 2024): ``alpha_v / max(1, alpha_v kappa max(|delta|, 1) ||z||_1)``,
    so that the step ``scale delta z`` cannot overshoot the TD target (their bound); shape ``batch``."""
    return K.u_obgd_scale(_f64(alpha_v), _f64(delta), K.gu_l1_norm(_f64(z)), _f64(kappa))


def obgd_td_lambda_update(
    v: Array, z: Array, delta: Array, alpha_v: Any, kappa: Any = C.DEFAULTS["critic_kappa"]
) -> Array:
    """TD(lambda) with ObGD's step size :func:`obgd_scale`: ``v + scale delta z``."""
    return td_lambda_update(v, z, delta, obgd_scale(z, delta, alpha_v, kappa))


def critic_step_scale(
    critic: str, z: Array, phi: Array, alpha_v: Any, delta: Array | None = None, kappa: Any = C.DEFAULTS["critic_kappa"]
) -> Any:
    """The effective step size of the critic step ``critic`` (one of :data:`CRITICS`).

    Every critic step is ``td_lambda_update(v, z, delta, critic_step_scale(critic, z, phi, alpha_v))``;
    "td" returns ``alpha_v`` itself (a float stays a float), the others shape ``batch``. "obgd" needs the TD
    error ``delta`` (and ObGD's ``kappa``).
    """
    critic = C.critic_name(critic)  # the one check of a critic's name (its message names the allowed ones)
    if critic == "obgd":
        if delta is None:
            raise ValueError("critic_step_scale('obgd', ...) needs the TD error delta")
        return obgd_scale(z, delta, alpha_v, kappa)
    if critic == "implicit":
        return implicit_td_scale(z, phi, alpha_v)
    if critic == "normalized":
        return normalized_td_scale(z, alpha_v)
    return alpha_v  # "td"


def implicit_eta(e: Array, beta: Any) -> Array:
    """Theorem 1's ``eta_t = 1 / (1 + beta * ||e_t||^2)``; eta = 1 for beta = 0 (NTD)."""
    return K.u_implicit_eta(dot(e, e), _f64(beta))


def npg_update(w: Array, e: Array, psi: Array, delta: Array, alpha: Any, beta: Any) -> Array:
    """One step of the NPG estimate ``w`` (compatible-advantage regression).

    For ``beta > 0`` this is I2NAC, eq. (9):
    ``w_{t+1} = w_t + alpha * (I - beta/(1 + beta ||e_t||^2) e_t e_t^T) (delta_t - w_t^T psi_t) e_t``,
    which, because ``(I - beta/(1+beta||e||^2) e e^T) e = eta_t e``, is
    ``w_t + alpha * eta_t * (delta_t - w_t^T psi_t) * e_t`` in O(n). It equals eq. (8), the solution of the
    implicit update eq. (7) (``(I + beta e e^T) w_{t+1} = (I + beta e e^T) w_t + alpha (delta - w^T psi) e``).
    For ``beta = 0`` it is the explicit INAC/NTD update, eq. (6):
    ``w_{t+1} = w_t + alpha * (delta_t - w_t^T psi_t) * e_t``.

    :param w: NPG estimate, shape ``(*batch, n)``
    :param e: actor eligibility trace e_t (already including psi_t), shape ``(*batch, n)``
    :param psi: compatible features psi_t = grad_theta log pi(a_t|s_t), shape ``(*batch, n)``
    :param delta: TD error delta_t, shape ``batch``
    :param alpha: step size alpha (float or shape ``batch``), alpha >= 0
    :param beta: implicit regulariser beta (float or shape ``batch``), beta >= 0; 0 gives eq. (6)
    """
    step = K.u_npg_step_size(_f64(alpha), implicit_eta(e, beta), _f64(delta), dot(w, psi))  # w^T psi: eq. (1)
    return K.gu_axpy(_f64(w), step, _f64(e))


def theorem1_norm_from_scalars(step: Any, c: Any, d: Any) -> Any:
    """``||I - step * e psi^T||_2`` from ``c = ||e|| ||psi||`` and ``d = e^T psi``, eq. (10).

    ``max{1, sqrt(1 + (step^2 c^2 - 2 step d + step c sqrt(step^2 c^2 + 4 - 4 step d)) / 2)}``.
    Valid for dimension n >= 3 (then n - 2 singular values equal 1). The inner square root is real because
    ``c >= |d|`` (Cauchy-Schwarz) gives ``step^2 c^2 - 4 step d + 4 >= (step d - 2)^2``.
    """
    return K.u_theorem1_norm(_f64(step), _f64(c), _f64(d))


class Theorem1Norms(NamedTuple):
    """The two spectral norms of Theorem 1 (each of shape ``batch``)."""

    explicit: Array  # ||I - alpha e psi^T||_2, eq. (10): INAC / NTD
    implicit: Array  # ||I - alpha E_t e psi^T||_2, eq. (11): I2NAC


def theorem1_norms(e: Array, psi: Array, alpha: Any, beta: Any) -> Theorem1Norms:
    """Theorem 1: the spectral norms that bound the growth of ``w`` when ``delta = 0``.

    ``||I - alpha e_t psi_t^T||_2`` (eq. 10) and ``||I - alpha E_t e_t psi_t^T||_2`` (eq. 11), where
    ``E_t = I - beta/(1 + beta ||e_t||^2) e_t e_t^T``, ``eta_t = 1/(1 + beta ||e_t||^2)``,
    ``c_t = ||e_t|| ||psi_t||``, ``d_t = e_t^T psi_t``; eq. (11) is eq. (10) with alpha replaced by
    alpha * eta_t. With lambda = 0 (``e = psi``) they reduce to Remark 1's eqs. (13)-(14).
    Valid for n >= 3.
    """
    c = np.sqrt(dot(e, e) * dot(psi, psi))
    d = dot(e, psi)
    explicit = theorem1_norm_from_scalars(alpha, c, d)
    implicit = theorem1_norm_from_scalars(alpha * implicit_eta(e, beta), c, d)
    return Theorem1Norms(explicit, implicit)


def l2_norm(x: Array) -> Array:
    """Euclidean norm over the last axis (shape ``batch``); non-finite entries give nan/inf."""
    return np.sqrt(dot(x, x))


def diverged(x: Array, threshold: float) -> Array:
    """Divergence test: ``True`` where ``||x||_2`` is non-finite or exceeds ``threshold`` (shape ``batch``).

    Written as ``not (norm <= threshold)`` so that nan (which compares False) counts as diverged.
    """
    return K.u_is_diverged(dot(x, x), _f64(threshold))
