"""RL Baselines3 Zoo launcher with I2NAC and INAC registered: ``i2nac-zoo train|enjoy|record_video ARGS...``.

rl-zoo3 has no plugin mechanism for outside algorithms; its documented route is a launcher that adds the
class to ``rl_zoo3.ALGOS`` (and, for ``-optimize``, a sampler and a converter to
``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER``) and then runs the zoo's own
script (and the two additions below: ramps, trial 0), so every rl-zoo3 option passes through unchanged::

    i2nac-zoo train --algo i2nac --env CartPole-v1 -conf zoo_configs/i2nac.yml  # = python -m rl_zoo3.train ...
    i2nac-zoo enjoy --algo i2nac --env CartPole-v1 -f logs --no-render          # = python -m rl_zoo3.enjoy ...
    i2nac-zoo record_video --algo i2nac --env CartPole-v1 -f logs -n 1000       # = python -m rl_zoo3.record_video

Registered names: ``i2nac`` (:class:`sb3_i2nac.I2NAC`) and ``inac`` (:class:`sb3_i2nac.INAC`); a config's
``learning_rate: ramp_<start>_<end>`` is the policy step :class:`sb3_i2nac.Ramp` (:func:`parse_ramp`). Importing this
module imports :mod:`sb3_i2nac`, which registers ``PendulumSwingUp-v0``; the zoo builds its envs from
``gym.spec(id)``, whose entry point is the importable string ``envs.pendulum:PendulumSwingUpEnv``, so
``--vec-env subproc`` workers find it too.

Tuning (``-optimize``) samples the paper's hyperparameters (see :func:`sample_i2nac_params`). A trial whose
``learn`` raises :class:`sb3_i2nac.DivergenceError` (a ``ValueError``) is pruned by the zoo's objective, which
turns ``AssertionError``/``ValueError`` into ``optuna.TrialPruned``. The best trial's hyperparameters can be
trained with ``train ... --storage FILE --study-name NAME --trial-id N``, trial 0 included: rl-zoo3 itself
loads a trial only when ``trial_id`` is truthy, so ``--trial-id 0`` would train the YAML's entry unchanged
without a word; the launcher loads trial 0 as the zoo loads any other (:func:`_with_trial_zero`).
If no trial of the study completed, the zoo's final report fails; ``i2nac-zoo`` then says so and exits 1.

rl-zoo3, optuna, requests and pandas (the last two imported by rl-zoo3 without being declared) are the
optional ``zoo`` extra; the package is not on PyPI, so from a clone of the repository:
``pip install -e ".[zoo]"``.
"""

from __future__ import annotations

import importlib
import runpy
import sys
from collections.abc import Sequence
from typing import Any

from sb3_i2nac import I2NAC, INAC, Ramp

INSTALL_HINT = 'pip install -e ".[zoo]" (from a clone of the repository)'
#: Optuna's message when a study is asked for its best trial and none has completed
NO_COMPLETED_TRIAL = "No trials are completed yet."

#: the zoo's names of the registered algorithms
ALGOS: dict[str, type[I2NAC]] = {"i2nac": I2NAC, "inac": INAC}

#: subcommand -> (zoo module, its entry function); record_video has none: it runs as ``__main__``, like ``-m``
COMMANDS: dict[str, tuple[str, str | None]] = {
    "train": ("rl_zoo3.train", "train"),
    "enjoy": ("rl_zoo3.enjoy", "enjoy"),
    "record_video": ("rl_zoo3.record_video", None),
}

# --- the search space of -optimize ---------------------------------------------------------------------------
# The paper's grid is logarithmic: alpha and alpha_v in [1e-4, 1e-1], alpha_theta in [1e-7, 1e-4],
# beta in {alpha, 2 alpha, 10 alpha, 1}. alpha_theta goes up to 1e-2 here: on short budgets (the zoo's use
# case) the fastest learning was measured at 1e-3 (PendulumSwingUp-v0, CartPole-v1).
NPG_LEARNING_RATE_RANGE = (1e-4, 1e-1)  # alpha, log-uniform
CRITIC_LEARNING_RATE_RANGE = (1e-4, 1e-1)  # alpha_v, log-uniform
LEARNING_RATE_RANGE = (1e-7, 1e-2)  # alpha_theta, log-uniform
ONE_MINUS_GAMMA_RANGE = (1e-3, 1e-1)  # gamma in [0.9, 0.999], log-uniform in 1 - gamma
TRACE_LAMBDA_CHOICES = (0.0, 0.5, 0.7, 0.8, 0.9, 0.95, 0.99)
FOURIER_ORDER_CHOICES = (3, 5, 7, 9)
#: beta as a multiple of alpha (so that beta >= alpha, Theorem 1), or the constant 1
BETA_RULES = {"alpha": 1.0, "2alpha": 2.0, "10alpha": 10.0, "1": None}


def _sample_common(trial: Any) -> dict[str, Any]:
    return {
        "npg_learning_rate": trial.suggest_float("npg_learning_rate", *NPG_LEARNING_RATE_RANGE, log=True),
        "critic_learning_rate": trial.suggest_float("critic_learning_rate", *CRITIC_LEARNING_RATE_RANGE, log=True),
        "learning_rate": trial.suggest_float("learning_rate", *LEARNING_RATE_RANGE, log=True),
        "one_minus_gamma": trial.suggest_float("one_minus_gamma", *ONE_MINUS_GAMMA_RANGE, log=True),
        "trace_lambda": trial.suggest_categorical("trace_lambda", list(TRACE_LAMBDA_CHOICES)),
        "fourier_order": trial.suggest_categorical("fourier_order", list(FOURIER_ORDER_CHOICES)),
    }


def convert_inac_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """Optuna's parameters (``trial.params``) -> INAC constructor arguments (``one_minus_gamma`` -> ``gamma``)."""
    params = dict(sampled_params)
    params["gamma"] = 1.0 - float(params.pop("one_minus_gamma"))
    params.pop("beta_rule", None)
    return params


def convert_i2nac_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """Optuna's parameters -> I2NAC constructor arguments; ``beta_rule`` -> ``beta`` (a multiple of alpha, or 1)."""
    rule = sampled_params.get("beta_rule", "alpha")
    params = convert_inac_params(sampled_params)
    factor = BETA_RULES[rule]
    params["beta"] = 1.0 if factor is None else factor * float(params["npg_learning_rate"])
    return params


def sample_inac_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """INAC sampler (the zoo's sampler signature): alpha, alpha_v, alpha_theta, gamma, lambda, Fourier order."""
    sampled = _sample_common(trial)
    trial.set_user_attr("gamma", 1.0 - sampled["one_minus_gamma"])
    return convert_inac_params(sampled)


def sample_i2nac_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """I2NAC sampler: INAC's parameters plus ``beta_rule`` in {alpha, 2alpha, 10alpha, 1}."""
    sampled = _sample_common(trial)
    sampled["beta_rule"] = trial.suggest_categorical("beta_rule", list(BETA_RULES))
    params = convert_i2nac_params(sampled)
    trial.set_user_attr("gamma", params["gamma"])
    trial.set_user_attr("beta", params["beta"])
    return params


#: a config's ``learning_rate: ramp_<start>_<end>``: the policy step ramps linearly from start to end over the run
#: (:class:`sb3_i2nac.Ramp`); rl-zoo3 itself knows only numbers and ``lin_<start>`` (linear decay to 0)
RAMP_PREFIX = "ramp_"


def parse_ramp(value: str) -> Ramp:
    """``"ramp_<start>_<end>"`` -> :class:`~sb3_i2nac.Ramp` (``ValueError`` naming the value otherwise)."""
    parts = value[len(RAMP_PREFIX) :].split("_") if value.startswith(RAMP_PREFIX) else []
    try:
        start, end = (float(p) for p in parts)
        return Ramp(start, end)
    except ValueError:
        raise ValueError(
            f"learning_rate {value!r}: a ramp is written ramp_<start>_<end>, e.g. ramp_1e-5_4e-5"
        ) from None


def _with_ramps(preprocess: Any) -> Any:
    """rl-zoo3's ``ExperimentManager._preprocess_schedules``, also turning ``learning_rate: ramp_<start>_<end>``
    into :class:`~sb3_i2nac.Ramp` (the saved config keeps the string)."""

    def preprocess_schedules(hyperparams: dict[str, Any]) -> dict[str, Any]:
        value = hyperparams.get("learning_rate")
        if not (isinstance(value, str) and value.startswith(RAMP_PREFIX)):
            return preprocess(hyperparams)
        ramp = parse_ramp(value)
        hyperparams = preprocess({**hyperparams, "learning_rate": ramp.start})  # the rest as the zoo does it
        hyperparams["learning_rate"] = ramp
        return hyperparams

    preprocess_schedules.with_ramps = True  # type: ignore[attr-defined]  (register() is idempotent)
    return preprocess_schedules


#: what the launcher prints when it loads ``--trial-id 0`` (rl-zoo3 prints "Loading from Optuna study..." for others)
TRIAL_ZERO_MESSAGE = "Loading trial 0 from the Optuna study (i2nac-zoo: rl-zoo3 alone skips --trial-id 0)..."


def _with_trial_zero(read: Any) -> Any:
    """rl-zoo3's ``ExperimentManager.read_hyperparameters``, also loading ``--trial-id 0``.

    The zoo merges a stored trial's hyperparameters into the YAML entry only ``if storage and study_name and
    trial_id``, so trial 0 (falsy) is skipped. For trial 0 this loads the trial as the zoo loads any other
    (``load_trial``, through the algorithm's converter) and merges it in the zoo's order: the YAML entry, then the
    trial, then ``-params`` (passed to the zoo as ``custom_hyperparams`` on top of the trial's, restored after).
    """

    def read_hyperparameters(self: Any) -> Any:
        if not (self.trial_id == 0 and self.storage and self.study_name):
            return read(self)
        print(TRIAL_ZERO_MESSAGE)
        trial = self.load_trial(self.storage, self.study_name, 0)
        custom = self.custom_hyperparams
        self.custom_hyperparams = {**trial, **(custom or {})}
        try:
            return read(self)
        finally:
            self.custom_hyperparams = custom

    read_hyperparameters.with_trial_zero = True  # type: ignore[attr-defined]  (register() is idempotent)
    read_hyperparameters.wrapped = read  # type: ignore[attr-defined]  (the zoo's own, for the tests)
    return read_hyperparameters


SAMPLERS = {"i2nac": sample_i2nac_params, "inac": sample_inac_params}
CONVERTERS = {"i2nac": convert_i2nac_params, "inac": convert_inac_params}


def register() -> None:
    """Add I2NAC/INAC, their samplers and converters to rl-zoo3's tables, ``ramp_<start>_<end>`` to its schedules
    and ``--trial-id 0`` to its trial loading (idempotent).

    :raises ImportError: if rl-zoo3 (or one of its dependencies, e.g. optuna) is not installed
    """
    import rl_zoo3.hyperparams_opt as hyperparams_opt
    import rl_zoo3.utils as zoo_utils
    from rl_zoo3.exp_manager import ExperimentManager

    zoo_utils.ALGOS.update(ALGOS)  # the dict that rl_zoo3.ALGOS, train, enjoy and exp_manager share
    hyperparams_opt.HYPERPARAMS_SAMPLER.update(SAMPLERS)
    hyperparams_opt.HYPERPARAMS_CONVERTER.update(CONVERTERS)
    if not getattr(ExperimentManager._preprocess_schedules, "with_ramps", False):
        ExperimentManager._preprocess_schedules = staticmethod(_with_ramps(ExperimentManager._preprocess_schedules))
    if not getattr(ExperimentManager.read_hyperparameters, "with_trial_zero", False):
        ExperimentManager.read_hyperparameters = _with_trial_zero(ExperimentManager.read_hyperparameters)


def _usage() -> str:
    return (
        "usage: i2nac-zoo {" + ",".join(COMMANDS) + "} [rl-zoo3 options...]\n"
        "Runs rl-zoo3's script with the algorithms 'i2nac' and 'inac' registered; "
        "'i2nac-zoo COMMAND --help' lists the zoo's options.\n"
        "example: i2nac-zoo train --algo i2nac --env PendulumSwingUp-v0 -conf zoo_configs/i2nac.yml"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``i2nac-zoo``: ``i2nac-zoo COMMAND ARGS...`` runs ``python -m rl_zoo3.COMMAND ARGS...``."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(_usage())
        return 0 if args else 2
    command, rest = args[0], args[1:]
    if command not in COMMANDS:
        print(f"i2nac-zoo: unknown command {command!r}\n{_usage()}", file=sys.stderr)
        return 2
    module_name, function = COMMANDS[command]
    try:
        register()
        # import what the command needs now, so that a missing dependency gives the hint, not a traceback
        module = importlib.import_module(module_name if function else "rl_zoo3.exp_manager")
    except ImportError as exc:
        print(f"i2nac-zoo needs the zoo extra (rl_zoo3 and its dependencies): {INSTALL_HINT}\n({exc})", file=sys.stderr)
        return 1
    sys.argv = [f"i2nac-zoo {command}", *rest]
    try:
        if function:
            getattr(module, function)()
        else:
            runpy.run_module(module_name, run_name="__main__", alter_sys=False)
    except ValueError as exc:
        # rl-zoo3's -optimize asks Optuna for the best trial after the trials; with none completed (all pruned,
        # diverged ones included) that raises this. The trials are already in the study: say so, no traceback.
        if str(exc) != NO_COMPLETED_TRIAL:
            raise
        print(
            "i2nac-zoo: no trial of the study has completed: every trial was pruned (a diverged run is pruned). "
            "The trials are in the study; try smaller step sizes or more trials.",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
