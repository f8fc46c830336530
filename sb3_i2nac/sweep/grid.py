"""Step-size grids as files: validation, expansion into runs, and deterministic shards.

A grid file (YAML; see ``grids/paper_grid.yml``) holds::

    name: paper                 # free text
    episodes: 1000              # episodes per run
    runs: 10                    # runs per hyperparameter set
    seed: 0                     # root of every random stream
    shard_size: 1024            # learners per shard (a shard is the unit of work, storage and resume)
    learner: {gamma, trace_lambda, warmup_episodes, fourier_order, divergence_threshold,
              episode_steps, policy_step, fisher_rate, alpha_theta_growth, growth_episodes,
              policy_kwargs}                                     # optional; defaults are LearnerSpec's
    algorithms:
      NTD:   {alpha: [...], alpha_v: [...], alpha_theta: [...]}             # beta = 0 (eq. 6)
      I2NAC: {alpha: [...], alpha_v: [...], alpha_theta: [...],
              beta: ["alpha", "2alpha", "10alpha", 1]}                       # beta rules (eq. 9)
      I2NAC_implicit: {..., critic: implicit}        # optional critic step: td (default), implicit, normalized
      NTD_best: [{alpha: [1e-4], alpha_v: [1e-3], alpha_theta: [5e-5]},     # a list of products: their union
                 {alpha: [5e-4], alpha_v: [5e-3], alpha_theta: [5e-5]}]     # (one critic per algorithm)

``beta`` entries are numbers or rules ``"<c>alpha"`` (``beta = c * alpha``), held to beta's own range: a
finite number > 0 (an algorithm with ``beta`` is I2NAC; one without it is explicit, NTD, beta = 0), ``c``
finite and > 0, no booleans, and no rule twice (``alpha`` and ``1alpha``, ``1`` and ``1.0`` are one rule).
``critic`` picks the critic's step (:data:`~sb3_i2nac.config.CRITICS`); an entry without it is
TD(lambda), and a file that does not mention it keeps its fingerprint.
The runs are enumerated in a fixed order (algorithm in file order, then beta rule, alpha, alpha_v,
alpha_theta, run) and cut into consecutive shards of ``shard_size``; each run draws its random numbers
from its own key (:meth:`Grid.run_keys`: seed, step sizes, repetition). So the runs' results depend on the
file only — never on how many workers ran them, or in which order, or whether a run was resumed.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from envs.params import pendulum_spaces
from sb3_i2nac.config import CRITICS, nonnegative
from sb3_i2nac.sweep.records import learner_key
from sb3_i2nac.sweep.spec import LearnerSpec

TOP_KEYS = {"name", "episodes", "runs", "seed", "shard_size", "learner", "algorithms"}
ALGO_KEYS = {"alpha", "alpha_v", "alpha_theta", "beta", "critic"}
STEP_KEYS = ("alpha", "alpha_v", "alpha_theta")
LEARNER_KEYS = LearnerSpec.keys()
_RULE = re.compile(r"^\s*([0-9.eE+-]*)\s*alpha\s*$")


class GridError(ValueError):
    """A grid file is invalid; the message names the key."""


@dataclass(frozen=True)
class HyperSet:
    """One hyperparameter set of the grid (``beta_rule`` is the file's text, e.g. "2alpha", or "0")."""

    algorithm: str
    beta_rule: str
    alpha: float
    alpha_v: float
    alpha_theta: float
    beta: float
    critic: str = "td"  # one of CRITICS


@dataclass
class Grid:
    """A validated grid: its sets, runs and shards."""

    config: dict[str, Any]
    sets: list[HyperSet]

    @property
    def runs(self) -> int:
        return int(self.config["runs"])

    @property
    def episodes(self) -> int:
        return int(self.config["episodes"])

    @property
    def seed(self) -> int:
        return int(self.config["seed"])

    @property
    def shard_size(self) -> int:
        return int(self.config["shard_size"])

    @property
    def num_runs(self) -> int:
        return len(self.sets) * self.runs

    @property
    def num_shards(self) -> int:
        return math.ceil(self.num_runs / self.shard_size)

    def learner_spec(self) -> LearnerSpec:
        return LearnerSpec(**self.config.get("learner", {}))

    def shard_runs(self, shard: int) -> np.ndarray:
        """Global run indices of a shard; run ``r`` is set ``r // runs``, repetition ``r % runs``."""
        start = shard * self.shard_size
        return np.arange(start, min(start + self.shard_size, self.num_runs))

    def run_keys(self, runs: np.ndarray) -> np.ndarray:
        """The runs' random-stream keys (uint64): a hash of the grid seed, the run's step sizes (alpha, alpha_v,
        alpha_theta) and its repetition — not its algorithm, beta rule or critic, so every algorithm of the same
        step sizes and repetition starts from the same theta0 and sees the same episode starts and noise
        (common random numbers), while sets of other step sizes are independent. A run's key, and so its
        result, does not depend on the shard it falls in or on which slice of the grid is run."""
        keys = []
        for r in runs:
            s = self.sets[int(r) // self.runs]
            keys.append(learner_key(self.seed, s.alpha, s.alpha_v, s.alpha_theta, int(r) % self.runs))
        return np.array(keys, dtype=np.uint64)

    def hyperparameters(self, runs: np.ndarray) -> dict[str, np.ndarray]:
        """Per-run step sizes (alpha, alpha_v, alpha_theta, beta) and critic codes (index into CRITICS)."""
        sets = [self.sets[int(r) // self.runs] for r in runs]
        out = {key: np.array([getattr(s, key) for s in sets]) for key in ("alpha", "alpha_v", "alpha_theta", "beta")}
        out["critic"] = np.array([CRITICS.index(s.critic) for s in sets], dtype=np.int64)
        return out

    def fingerprint(self) -> str:
        """Hash of everything that determines the results (the run/episode counts may be overridden)."""
        return hashlib.sha256(json.dumps(self.config).encode()).hexdigest()[:16]  # order matters: it orders the runs


def _positive_number(where: str, value: Any) -> float:
    if isinstance(value, bool):  # YAML's true is no step size
        raise GridError(f"{where}: expected a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise GridError(f"{where}: expected a number, got {value!r}") from None
    if not (math.isfinite(number) and number > 0):
        raise GridError(f"{where}: step sizes must be finite and > 0, got {value!r}")
    return number


def _positive_int(where: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise GridError(f"{where}: expected an int >= 1, got {value!r}")
    return value


def _beta_rule(where: str, rule: Any) -> tuple[str, tuple[str, float]]:
    """One ``beta`` entry as ``(label, rule)``: ``("2alpha", ("alpha", 2.0))`` (beta = 2 alpha) or ``("1",
    ("number", 1.0))``; held to beta's range (I2NAC: finite and > 0; booleans refused)."""
    if isinstance(rule, bool):
        raise GridError(f"{where}: expected a number or a '<c>alpha' rule, got {rule!r}")
    match = _RULE.match(rule) if isinstance(rule, str) else None
    if match:
        coef = match.group(1)
        try:
            factor = float(coef) if coef else 1.0
        except ValueError:
            raise GridError(f"{where}: cannot read the beta rule {rule!r}") from None
        if not (math.isfinite(factor) and factor > 0):
            raise GridError(
                f"{where}: the beta rule {rule!r} needs a finite c > 0 in c*alpha (I2NAC's beta is > 0; beta = 0 is "
                "NTD, an algorithm without beta)"
            )
        return rule.replace(" ", ""), ("alpha", factor)
    try:
        number = nonnegative(where, rule)
    except ValueError as err:
        raise GridError(f"{err} (or a '<c>alpha' rule)") from None
    if number == 0:
        raise GridError(f"{where}: I2NAC's beta must be > 0, got {rule!r} (beta = 0 is NTD, an algorithm without beta)")
    return str(rule), ("number", number)


def _beta_values(where: str, rules: Any, alpha: float) -> list[tuple[str, float]]:
    """The ``(label, beta)`` of each rule at ``alpha``; refuses a rule out of range, a rule listed twice (in any
    spelling) and a beta that is not finite and > 0 at this alpha."""
    if not isinstance(rules, list) or not rules:
        raise GridError(f"{where}: expected a non-empty list of numbers or 'c*alpha' rules, got {rules!r}")
    out, seen = [], {}
    for rule in rules:
        label, (kind, value) = _beta_rule(where, rule)
        if (kind, value) in seen:
            raise GridError(
                f"{where}: {seen[(kind, value)]!r} and {rule!r} are the same beta rule (the same sets twice)"
            )
        seen[(kind, value)] = rule
        beta = value * alpha if kind == "alpha" else value
        if not (math.isfinite(beta) and beta > 0):
            raise GridError(
                f"{where}: the rule {rule!r} gives beta = {beta!r} at alpha = {alpha:g}; beta must be finite and > 0"
            )
        out.append((label, beta))
    return out


def _rule_key(label: str) -> tuple[str, float]:
    """A set's beta rule as one value per rule, whatever its spelling (``"0"``: NTD's)."""
    return ("none", 0.0) if label == "0" else _beta_rule("beta", label)[1]


def parse_grid(
    config: dict[str, Any],
    episodes: int | None = None,
    runs: int | None = None,
    beta_rules: list[str] | None = None,
    shard_size: int | None = None,
    algorithms: list[str] | None = None,
    learner: dict[str, Any] | None = None,
    step_sizes: dict[str, Any] | None = None,
    seed: int | None = None,
) -> Grid:
    """Validate a grid mapping (before any compute) and expand its sets.

    Overrides replace the file's counts; ``algorithms`` keeps only those algorithm entries (in the file's
    order); ``beta_rules`` keeps only those beta entries (as written in the file, e.g. ``["alpha"]`` for the
    paper's beta = alpha slice); ``step_sizes`` keeps only those values of a step-size list
    (``{"alpha_theta": [1e-4, 5e-5]}``: every entry's ``alpha_theta`` cut to them, in the file's order; a grid
    too long for one machine's session runs as parts of this kind, whose runs are the whole grid's and whose
    reports ``i2nac-sweep compare`` joins); ``shard_size`` the learners per shard; ``learner`` sets learner
    settings, dotted keys reaching into ``policy_kwargs`` (``{"policy_kwargs.init_scale": 1.0}``). The
    overrides become part of the config (and of its fingerprint; a run's random stream does not depend on its
    shard); ``seed`` replaces the root of every run's random stream (another draw of θ0, episode starts and
    noise for the same grid: a replication).
    """
    if not isinstance(config, dict):
        raise GridError(f"a grid file must hold a mapping, got {type(config).__name__}")
    unknown = set(config) - TOP_KEYS
    if unknown:
        raise GridError(f"unknown key(s) {sorted(unknown)}; allowed: {sorted(TOP_KEYS)}")
    for key in ("episodes", "runs", "algorithms"):
        if key not in config:
            raise GridError(f"missing key {key!r}")
    config = dict(config)
    config.setdefault("seed", 0)
    config.setdefault("shard_size", 1024)
    if episodes is not None:
        config["episodes"] = episodes
    if runs is not None:
        config["runs"] = runs
    if seed is not None:
        config["seed"] = seed
    if shard_size is not None:
        config["shard_size"] = shard_size
    if algorithms is not None:
        config["algorithms"] = _select_algorithms(config.get("algorithms"), algorithms)
    if beta_rules is not None:
        config["algorithms"] = _select_beta_rules(config.get("algorithms"), beta_rules)
    if step_sizes is not None:
        config["algorithms"] = _select_step_sizes(config.get("algorithms"), step_sizes)
    _positive_int("episodes", config["episodes"])
    _positive_int("runs", config["runs"])
    _positive_int("shard_size", config["shard_size"])
    if isinstance(config["seed"], bool) or not isinstance(config["seed"], int):
        raise GridError(f"seed: expected an int, got {config['seed']!r}")
    settings = config.get("learner", {}) or {}
    if not isinstance(settings, dict):
        raise GridError("learner: expected a mapping")
    if learner:
        settings = _override_learner(settings, learner)
    learner = settings
    unknown = set(learner) - LEARNER_KEYS
    if unknown:
        raise GridError(f"learner: unknown key(s) {sorted(unknown)}; allowed: {sorted(LEARNER_KEYS)}")
    _validate_learner(learner)
    config["learner"] = learner

    algorithms = config["algorithms"]
    if not isinstance(algorithms, dict) or not algorithms:
        raise GridError("algorithms: expected a non-empty mapping of algorithm name -> step-size lists")
    sets: list[HyperSet] = []
    for name, spec in algorithms.items():
        entries = spec if isinstance(spec, list) and spec else [spec]
        critics = set()
        for index, entry in enumerate(entries):
            where = f"algorithms.{name}" if entry is spec else f"algorithms.{name}[{index}]"
            sets += _expand_entry(str(name), where, entry)
            critics.add(sets[-1].critic)
        if len(critics) > 1:
            raise GridError(f"algorithms.{name}: its entries name different critics {sorted(critics)}")
        mine = [s for s in sets if s.algorithm == str(name)]
        seen: dict[tuple, HyperSet] = {}
        for s in mine:
            key = (_rule_key(s.beta_rule), s.alpha, s.alpha_v, s.alpha_theta)
            if key in seen:
                rule = s.beta_rule if s.beta_rule == seen[key].beta_rule else f"{seen[key].beta_rule} = {s.beta_rule}"
                raise GridError(
                    f"algorithms.{name}: the set (beta {rule}, alpha, alpha_v, alpha_theta = "
                    f"{s.alpha:g}, {s.alpha_v:g}, {s.alpha_theta:g}) is listed twice"
                )
            seen[key] = s
    if not sets:
        raise GridError("the grid is empty")
    return Grid(config, sets)


def _expand_entry(name: str, where: str, spec: Any) -> list[HyperSet]:
    """The sets of one step-size product (``{alpha: [...], alpha_v: [...], alpha_theta: [...], beta, critic}``)."""
    if not isinstance(spec, dict):
        raise GridError(f"{where}: expected a mapping (or a list of mappings)")
    unknown = set(spec) - ALGO_KEYS
    if unknown:
        raise GridError(f"{where}: unknown key(s) {sorted(unknown)}; allowed: {sorted(ALGO_KEYS)}")
    lists = {}
    for key in STEP_KEYS:
        values = spec.get(key)
        if not isinstance(values, list) or not values:
            raise GridError(f"{where}.{key}: expected a non-empty list of step sizes")
        lists[key] = [_positive_number(f"{where}.{key}", x) for x in values]
    critic = spec.get("critic", "td")
    if critic not in CRITICS:
        raise GridError(f"{where}.critic: expected one of {list(CRITICS)}, got {critic!r}")
    beta_rules = spec.get("beta")
    if beta_rules is not None:
        _beta_values(f"{where}.beta", beta_rules, 1.0)  # validate the rules once, with alpha = 1
    sets = []
    for rule_index in range(len(beta_rules) if beta_rules is not None else 1):
        for alpha, alpha_v, alpha_theta in itertools.product(lists["alpha"], lists["alpha_v"], lists["alpha_theta"]):
            if beta_rules is None:
                rule, beta = "0", 0.0
            else:
                rule, beta = _beta_values(f"{where}.beta", beta_rules, alpha)[rule_index]
            sets.append(HyperSet(name, rule, alpha, alpha_v, alpha_theta, beta, critic))
    return sets


def _select_algorithms(algorithms: Any, keep: list[str]) -> dict[str, Any]:
    if not isinstance(algorithms, dict):
        raise GridError("algorithms: expected a mapping")
    missing = [name for name in keep if name not in algorithms]
    if missing:
        raise GridError(f"--algorithms: {missing} not in the file's algorithms {list(algorithms)}")
    return {name: spec for name, spec in algorithms.items() if name in keep}


def _select_beta_rules(algorithms: Any, keep: list[str]) -> dict[str, Any]:
    if not isinstance(algorithms, dict):
        raise GridError("algorithms: expected a mapping")
    wanted = {str(rule).replace(" ", "") for rule in keep}
    out, found = {}, set()

    def select(spec: Any) -> Any:
        """The entry with only the wanted rules (None: it has beta rules, none of them wanted)."""
        if isinstance(spec, dict) and spec.get("beta") is not None:
            kept = [rule for rule in spec["beta"] if str(rule).replace(" ", "") in wanted]
            found.update(str(rule).replace(" ", "") for rule in kept)
            return {**spec, "beta": kept} if kept else None
        return spec

    for name, spec in algorithms.items():
        entries = spec if isinstance(spec, list) else [spec]
        kept = [entry for entry in map(select, entries) if entry is not None]
        if not kept:
            raise GridError(f"algorithms.{name}.beta: none of {sorted(wanted)} is in its beta list(s)")
        out[name] = kept if isinstance(spec, list) else kept[0]
    missing = wanted - found
    if missing:
        raise GridError(f"--beta-rules: {sorted(missing)} not in any algorithm's beta list")
    return out


def _select_step_sizes(algorithms: Any, keep: dict[str, Any]) -> dict[str, Any]:
    """The entries with each named step-size list cut to the kept values (an entry left with none is dropped)."""
    if not isinstance(algorithms, dict):
        raise GridError("algorithms: expected a mapping")
    if not isinstance(keep, dict) or not keep:
        raise GridError("--step-sizes: expected KEY=[values] with KEY one of " + ", ".join(STEP_KEYS))
    wanted: dict[str, list[float]] = {}
    for key, values in keep.items():
        if key not in STEP_KEYS:
            raise GridError(f"--step-sizes: unknown step size {key!r}; allowed: {list(STEP_KEYS)}")
        values = values if isinstance(values, list) else [values]
        if not values:
            raise GridError(f"--step-sizes {key}: expected a non-empty list of step sizes")
        wanted[key] = [_positive_number(f"--step-sizes {key}", v) for v in values]
    found: dict[str, set[float]] = {key: set() for key in wanted}

    def select(spec: Any) -> Any:
        """The entry with only the wanted values (None: one of its lists has none of them)."""
        if not isinstance(spec, dict):
            return spec  # refused, naming the entry, by the expansion
        out = dict(spec)
        for key, values in wanted.items():
            listed = spec.get(key)
            if not isinstance(listed, list):
                return spec  # refused by the expansion
            out[key] = [x for x in listed if _is_number(x) and float(x) in values]
            if not out[key]:
                return None
        for key in wanted:
            found[key].update(float(x) for x in out[key])
        return out

    kept = {}
    for name, spec in algorithms.items():
        entries = spec if isinstance(spec, list) else [spec]
        kept[name] = [entry for entry in map(select, entries) if entry is not None]
    for key, values in wanted.items():
        missing = [v for v in values if v not in found[key]]
        if missing:
            raise GridError(f"--step-sizes {key}: {_listing({key: missing})} not in any algorithm's {key} list")
    out = {}
    for name, spec in algorithms.items():
        if not kept[name]:
            raise GridError(f"algorithms.{name}: no set has the kept step sizes {_listing(wanted)}")
        out[name] = kept[name] if isinstance(spec, list) else kept[name][0]
    return out


def _listing(values: dict[str, list[float]]) -> str:
    return ", ".join(f"{key}=[{', '.join(f'{v:g}' for v in vs)}]" for key, vs in values.items())


def _is_number(value: Any) -> bool:
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return not isinstance(value, bool)


def _override_learner(settings: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``settings`` with ``overrides`` applied: ``"gamma"`` replaces a setting, ``"policy_kwargs.init_scale"``
    one policy keyword (unknown names fail in the validation that follows)."""
    out = {**settings, "policy_kwargs": dict(settings.get("policy_kwargs") or {})}
    for key, value in overrides.items():
        head, _, rest = str(key).partition(".")
        if rest and head != "policy_kwargs":
            raise GridError(f"--learner {key}: only policy_kwargs.<name> takes a dotted key")
        if rest:
            out["policy_kwargs"][rest] = value
        else:
            out[head] = value
    if not out["policy_kwargs"] and "policy_kwargs" not in settings:
        del out["policy_kwargs"]
    return out


def _validate_learner(learner: dict[str, Any]) -> None:
    """The settings as :class:`~sb3_i2nac.sweep.spec.LearnerSpec` validates them (the rules of I2NAC's own
    arguments), and the policy keywords as the policy does, on the paper's spaces."""
    try:
        spec = LearnerSpec(**learner)
    except ValueError as err:
        raise GridError(f"learner.{err}") from None
    if spec.policy_kwargs:
        from sb3_i2nac.policies import I2NACPolicy  # torch: loaded only for a grid that sets policy keywords

        try:
            I2NACPolicy(*pendulum_spaces(spec.env_params, np.float64), **spec.policy_kwargs)
        except (TypeError, ValueError) as err:
            raise GridError(f"learner.policy_kwargs: {err}") from None


def load_grid(path: str | Path, **overrides: Any) -> Grid:
    """Read and validate a grid file; ``overrides`` (episodes, runs, seed, beta_rules, step_sizes, shard_size,
    algorithms, learner) as in :func:`parse_grid`."""
    try:
        config = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as err:
        raise GridError(f"{path}: not valid YAML: {err}") from None
    return parse_grid(config, **overrides)
