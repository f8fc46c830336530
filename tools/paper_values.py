"""The values README.md, docs/results/README.md and docs/bench/race/README.md quote, computed from the committed
result files; each function returns the text a doc shows, formatted as it shows it. ``tools/render_docs.py``
renders the docs' marked values with them: ``<!--{rate('ntd_r10_e8000')}-->66.2 % [61.0, 71.0]<!--{}-->``.

- **The paper's grid** (``docs/results/<folder>/``: ``sets.csv``, ``table1.csv``, ``manifest.json``,
  ``paired.json``). A *group* of sets is named by its folder, ``'ntd_r10_e8000'``, or, where a folder holds two
  algorithms, by folder and algorithm: ``'seed1_r10_e2000:NTD'``. Two groups are paired by triple
  (alpha, alpha_v, alpha_theta), over the triples both hold (``within``: only those a third group holds too;
  ``alpha``, ``alpha_max``: only that alpha, or alphas up to it), in sorted triple order, as ``i2nac-sweep
  compare`` takes them; a difference is ``b − a``, as ``paired.json``'s ``mean_b_minus_a``.
- **The race** (``docs/bench/race/<folder>/``: ``race.json`` and the seed files ``<contender>/seed_<k>.json``;
  folder ``''``: the full record). A *run* is ``'<folder>/<contender>'`` or ``'<contender>'`` (the full record).
- **The guide's benchmarks** (``docs/bench/<file>.json``): speed and learning.

Signed numbers are written with a minus sign, ``−0.134``, and a plus, ``+0.044``; a p-value with two significant
digits, ``1.5e-18``, ``4.1e-5``, ``0.0033``.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import statistics
import sys
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from sb3_i2nac.sweep.rows import read_sets_csv, triple
from sb3_i2nac.sweep.stats import bootstrap_mean_interval, sign_test_p, wilson_interval

ROOT = Path(__file__).resolve().parents[1]
#: the paper grid's results folders
RESULTS = ROOT / "docs" / "results"
#: the race's folders (the full record at the top, one folder per other run)
RACE = ROOT / "docs" / "bench" / "race"
#: the guide's benchmark files
BENCH = ROOT / "docs" / "bench"
#: the quantities a run can diverge by, in the order the README's table lists them
QUANTITIES = ("w", "theta", "v")
#: numbers the docs write as words
WORDS = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten")

__all__ = [
    "group", "sets", "runs", "episodes", "divergent", "surviving", "rate", "warmup_split", "first_quantities",
    "late_runs", "later_diverging", "only_divergent", "both_survive", "higher", "sign_p", "difference",
    "difference_range", "standardised_sd", "top_overlap", "best_set", "best_triple", "table1", "table1_rate",
    "paired", "paired_mean", "race_row", "race_median", "race_ratio", "reached", "seeds_of", "reach_rate",
    "reach_at", "brackets", "bracket_row", "bracket_ratio", "speed", "speed_minutes", "learning", "learning_steps",
]  # fmt: skip

Triple = tuple[float, float, float]


def signed(x: float, digits: int = 3) -> str:
    """``+0.044`` / ``−0.008``: a sign always, a minus sign for a minus."""
    return f"{x:+.{digits}f}".replace("-", "−")


def p_value(p: float) -> str:
    """A p-value with two significant digits, its exponent without a leading zero: ``4.1e-5``."""
    return f"{p:.2g}".replace("e-0", "e-")


def _words(n: int) -> str:
    return WORDS[n] if 0 <= n < len(WORDS) else str(n)


# --- the paper's grid: groups of sets ------------------------------------------------------------------------


@cache
def _rows(path: Path) -> tuple[dict[str, Any], ...]:
    return tuple(read_sets_csv(path))


@cache
def _json(path: Path) -> Any:
    return json.loads(path.read_text())


def _folder(spec: str) -> Path:
    return RESULTS / spec.partition(":")[0]


def _config(spec: str) -> dict[str, Any]:
    return _json(_folder(spec) / "manifest.json")["config"]


def group(spec: str) -> dict[Triple, dict[str, Any]]:
    """A group's sets (``read_sets_csv`` rows) by triple: ``'folder'`` or ``'folder:ALGORITHM'``."""
    algorithm = spec.partition(":")[2]
    rows = [r for r in _rows(_folder(spec) / "sets.csv") if not algorithm or r["algorithm"] == algorithm]
    by_triple = {triple(r): r for r in rows}
    if not rows or len(by_triple) != len(rows):
        raise ValueError(f"{spec}: {len(rows)} sets, {len(by_triple)} triples (a folder of two algorithms: name one)")
    return by_triple


def sets(spec: str) -> str:
    """The number of sets of a group: ``343``."""
    return str(len(group(spec)))


def runs(spec: str) -> str:
    """The number of runs of a group (sets × runs per set): ``3430``."""
    return str(len(group(spec)) * _config(spec)["runs"])


def episodes(spec: str) -> str:
    """The episodes per run of a group's grid: ``8000``."""
    return str(_config(spec)["episodes"])


def _warmup(spec: str) -> int:
    return _config(spec)["learner"]["warmup_episodes"]


def divergent(spec: str) -> str:
    """The number of divergent sets of a group (any run diverged)."""
    return str(sum(r["divergent"] for r in group(spec).values()))


def surviving(spec: str) -> str:
    """The number of sets of a group where no run diverged."""
    return str(sum(not r["divergent"] for r in group(spec).values()))


def rate(spec: str) -> str:
    """A group's divergent-set rate with its Wilson 95 % interval: ``66.2 % [61.0, 71.0]``."""
    rows = group(spec).values()
    n = sum(r["divergent"] for r in rows)
    low, high = wilson_interval(n, len(rows))
    return f"{100 * n / len(rows):.1f} % [{100 * low:.1f}, {100 * high:.1f}]"


def _late(spec: str) -> list[dict[str, Any]]:
    """A group's divergent sets whose first divergence came after the warm-up."""
    return [r for r in group(spec).values() if r["divergent"] and r["first_diverged_episode"] >= _warmup(spec)]


def warmup_split(spec: str) -> str:
    """A group's divergent sets that diverged first during the warm-up / after it: ``203 / 24``."""
    late = len(_late(spec))
    return f"{int(divergent(spec)) - late} / {late}"


def first_quantities(spec: str) -> str:
    """A group's runs by the quantity that diverged first, w / θ / v: ``965 / 26 / 1059``."""
    rows = group(spec).values()
    return " / ".join(str(sum(r["diverged_quantities"].get(q, 0) for r in rows)) for q in QUANTITIES)


def late_runs(spec: str, quantity: str | None = None) -> str:
    """The runs of a group's sets that diverged first after the warm-up (those that diverged), or those of them
    that diverged by ``quantity``: ``46``, ``late_runs(..., 'theta')``: ``41``."""
    return str(sum(n for r in _late(spec) for q, n in r["diverged_quantities"].items() if quantity in (None, q)))


def later_diverging(short: str, long: str, quantity: str | None = None) -> str:
    """In words, the runs that diverge between the end of ``short`` and the end of ``long`` (the same grid run
    longer: its runs' first episodes are ``short``'s runs), or those of them by ``quantity``: ``three``."""
    x, y = group(short), group(long)
    if set(x) != set(y):
        raise ValueError(f"{short} and {long} hold other triples")
    if quantity is None:
        return _words(sum(y[t]["diverged_runs"] - x[t]["diverged_runs"] for t in y))
    return _words(sum(y[t]["diverged_quantities"].get(quantity, 0) - x[t]["diverged_quantities"].get(quantity, 0)
                      for t in y))  # fmt: skip


# --- the paper's grid: two groups paired by triple -----------------------------------------------------------


def _paired_triples(
    a: str, b: str, within: str | None = None, alpha: float | None = None, alpha_max: float | None = None
) -> tuple[dict, dict, list[Triple]]:
    x, y = group(a), group(b)
    common = set(x) & set(y) & (set(group(within)) if within else set(x))
    common = {t for t in common if (alpha is None or t[0] == alpha) and (alpha_max is None or t[0] <= alpha_max)}
    return x, y, sorted(common)


def _survivors(a: str, b: str, **where: Any) -> tuple[dict, dict, list[Triple]]:
    x, y, triples = _paired_triples(a, b, **where)
    return x, y, [t for t in triples if not x[t]["divergent"] and not y[t]["divergent"]]


def _differences(a: str, b: str, **where: Any) -> np.ndarray:
    """``b − a``'s final reward per triple where both survive, in sorted triple order."""
    x, y, both = _survivors(a, b, **where)
    return np.array([y[t]["final_reward"] - x[t]["final_reward"] for t in both])


def only_divergent(a: str, b: str, **where: Any) -> str:
    """The triples divergent for group ``a`` and not for ``b``: ``80``."""
    x, y, triples = _paired_triples(a, b, **where)
    return str(sum(x[t]["divergent"] and not y[t]["divergent"] for t in triples))


def both_survive(a: str, b: str, **where: Any) -> str:
    """The triples where neither group diverges: ``116``."""
    return str(len(_survivors(a, b, **where)[2]))


def higher(a: str, b: str, **where: Any) -> str:
    """The triples, of those where both survive, where group ``a`` ends higher than ``b``: ``13``."""
    return str(int((_differences(a, b, **where) < 0).sum()))


def sign_p(a: str, b: str, **where: Any) -> str:
    """The sign test's p of ``a`` against ``b`` where both survive (ties dropped): ``1.5e-18``."""
    diff = _differences(a, b, **where)
    return p_value(sign_test_p(int((diff > 0).sum()), int((diff < 0).sum())))


def difference(a: str, b: str, interval: bool = True, **where: Any) -> str:
    """The mean final reward of ``b − a`` where both survive with its bootstrap 95 % interval over triples:
    ``+0.429 [+0.344, +0.514]`` (``interval=False``: the mean alone)."""
    diff = _differences(a, b, **where)
    if not interval:
        return signed(diff.mean())
    low, high = bootstrap_mean_interval(diff)
    return f"{signed(diff.mean())} [{signed(low)}, {signed(high)}]"


def difference_range(a: str, b: str, digits: int = 2, **where: Any) -> str:
    """The mean final reward of ``b − a`` where both survive, per alpha (of the triples ``where`` keeps): the one
    nearest 0 to the farthest, ``−0.31 to −0.37``."""
    alphas = sorted({t[0] for t in _paired_triples(a, b, **where)[2]})
    means = sorted((_differences(a, b, **{**where, "alpha": al}).mean() for al in alphas), key=abs)
    return f"{signed(means[0], digits)} to {signed(means[-1], digits)}"


def _standardised(a: str, b: str) -> tuple[np.ndarray, list[Triple], dict, dict]:
    x, y, both = _survivors(a, b)
    diff = np.array([y[t]["final_reward"] - x[t]["final_reward"] for t in both])
    spread = np.array([np.hypot(x[t]["final_reward_std"], y[t]["final_reward_std"]) for t in both])
    return diff / (spread / np.sqrt(_config(a)["runs"])), both, x, y


def standardised_sd(a: str, b: str) -> str:
    """Two groups of the same sets (two seeds), where both survive: the s.d. of their final rewards'
    differences, each over its standard error from the two sets' s.d. over their runs: ``1.04``."""
    return f"{_standardised(a, b)[0].std():.2f}"


def top_overlap(a: str, b: str, k: int = 5) -> str:
    """Of the ``k`` best triples of each group (final reward, where both survive), how many are the same: ``2``."""
    _, both, x, y = _standardised(a, b)
    best = [set(sorted(both, key=lambda t, g=g: -g[t]["final_reward"])[:k]) for g in (x, y)]
    return str(len(best[0] & best[1]))


def _best(spec: str) -> tuple[Triple, dict[str, Any]]:
    return max(((t, r) for t, r in group(spec).items() if not r["divergent"]), key=lambda tr: tr[1]["final_reward"])


def best_set(spec: str, again: str | None = None, std: bool = True) -> str:
    """A group's best surviving set: its final reward, mean (s.d.) over its runs, ``0.897 (0.010)``; ``again``:
    the set of the same triple in that group (another seed's); ``std=False``: the mean alone."""
    t, row = _best(spec)
    row = group(again)[t] if again else row
    return f"{row['final_reward']:.3f}" + (f" ({row['final_reward_std']:.3f})" if std else "")


def best_triple(spec: str) -> str:
    """A group's best surviving set's triple: ``(5e-4, 5e-2, 5e-6)``."""
    return "(" + ", ".join(f"{x:.0e}".replace("e-0", "e-") for x in _best(spec)[0]) + ")"


def table1(folder: str, column: str, row: str | None = None) -> str:
    """A cell of a folder's ``table1.csv`` (of its one group, or of the group ``row``)."""
    with open(RESULTS / folder / "table1.csv", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if row in (None, r["group"])]
    if len(rows) != 1:
        raise ValueError(f"{folder}/table1.csv: {len(rows)} rows of group {row!r}")
    return rows[0][column]


def table1_rate(folder: str, row: str | None = None) -> str:
    """A ``table1.csv`` row's divergent-set rate and its interval: ``40.8 % [35.7, 46.1]``."""
    low, mid, high = (100 * float(table1(folder, c, row)) for c in ("rate_low", "rate", "rate_high"))
    return f"{mid:.1f} % [{low:.1f}, {high:.1f}]"


def _pair(folder: str, a: str | None, b: str | None) -> dict[str, Any]:
    found = [
        p for p in _json(RESULTS / folder / "paired.json")["paired"] if a in (None, p["a"]) and b in (None, p["b"])
    ]
    if len(found) != 1:
        raise ValueError(f"{folder}/paired.json: {len(found)} pairs of a={a!r}, b={b!r}")
    return found[0]


def paired(folder: str, field: str, a: str | None = None, b: str | None = None) -> str:
    """A field of a pair of a folder's ``paired.json`` (its one pair, or that of groups ``a`` and ``b``): a count
    as it is, ``sign_test_p`` as a p-value, an interval ``[+0.344, +0.514]``, another number signed."""
    value = _pair(folder, a, b)[field]
    if isinstance(value, list):
        return f"[{signed(value[0])}, {signed(value[1])}]"
    if isinstance(value, int):
        return str(value)
    return p_value(value) if field == "sign_test_p" else signed(value)


def paired_mean(folder: str, a: str | None = None, b: str | None = None) -> str:
    """A pair's mean difference with its interval: ``+0.429 [+0.344, +0.514]``."""
    return f"{paired(folder, 'mean_b_minus_a', a, b)} {paired(folder, 'mean_b_minus_a_95ci', a, b)}"


# --- the race ---------------------------------------------------------------------------------------------------


def _race_module() -> Any:
    """``benchmarks/race.py`` as a module (its summary of seed files)."""
    if "race" not in sys.modules:  # registered before it runs: its dataclasses look their module up there
        spec = importlib.util.spec_from_file_location("race", ROOT / "benchmarks" / "race.py")
        sys.modules["race"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["race"])
    return sys.modules["race"]


def _contender(folder: str, contender: str) -> dict[str, Any]:
    return _json(RACE / folder / "race.json")["contenders"][contender]


def _seed_files(folder: str, contender: str, seeds: Any = None) -> list[dict[str, Any]]:
    """A contender's seed files, in seed order (those of ``seeds``, or every one)."""
    paths = sorted((RACE / folder / contender).glob("seed_*.json"), key=lambda p: int(p.stem.split("_")[1]))
    files = [_json(p) for p in paths]
    return files if seeds is None else [f for f in files if f["seed"] in set(seeds)]


def _run(run: str) -> tuple[str, str]:
    folder, _, contender = run.rpartition("/")
    return folder, contender


def _seconds(value: float | None) -> str:
    return "not reached" if value is None else f"{value:.0f}" if value >= 10 else f"{value:.1f}"


def race_row(folder: str, contender: str, seeds: Any = None) -> str:
    """A race table's cells after the contender's label: seeds reaching 0.8 [Wilson 95 %] | median env steps
    (reached) | median CPU s (reached) | median CPU s (all seeds) | diverged. From the folder's ``race.json``, or,
    given ``seeds``, from those seed files by the race's own summary (``race.summarise``)."""
    if seeds is None:
        c = _contender(folder, contender)
    else:
        files = _seed_files(folder, contender, seeds)
        if [f["seed"] for f in files] != list(seeds):
            raise ValueError(f"{folder}/{contender}: seed files {[f['seed'] for f in files]}, not {list(seeds)}")
        c = _race_module().summarise(files)
    low, high = c["fraction_95ci"]
    return (
        f"{c['reached']} / {len(c['seeds'])} [{low:.2f}, {high:.2f}] | {c['median_of_reached']['steps']:,.0f} | "
        f"{_seconds(c['median_of_reached']['cpu_s'])} | {_seconds(c['median_of_all']['cpu_s'])} | {c['diverged']}"
    )


def _median(folder: str, contender: str, key: str, over: str) -> float | None:
    return _contender(folder, contender)[f"median_of_{over}"][key]


def race_median(folder: str, contender: str, key: str = "cpu_s", over: str = "all") -> str:
    """A contender's median (``over`` ``'all'`` seeds or the ``'reached'`` ones) from ``race.json``, as the
    tables write it: CPU s ``19`` (``1.0`` below 10), env steps ``1,550,000``."""
    value = _median(folder, contender, key, over)
    return f"{value:,.0f}" if key == "steps" and value is not None else _seconds(value)


def race_ratio(folder: str, a: str, b: str, key: str = "cpu_s", over: str = "all", digits: int = 2) -> str:
    """The ratio of two contenders' medians in ``race.json``: ``0.47``."""
    return f"{_median(folder, a, key, over) / _median(folder, b, key, over):.{digits}f}"


def reached(*runs: str) -> str:
    """The seeds that reached 0.8, over the runs' ``race.json`` entries together: ``36``."""
    return str(sum(_contender(*_run(r))["reached"] for r in runs))


def seeds_of(*runs: str) -> str:
    """The seeds of the runs together: ``40``."""
    return str(sum(len(_contender(*_run(r))["seeds"]) for r in runs))


def reach_rate(*runs: str, interval: bool = True) -> str:
    """The runs' seeds that reached, together, in percent with the Wilson 95 % interval: ``90 % [77, 96]``
    (``interval=False``: ``90 %``)."""
    k, n = int(reached(*runs)), int(seeds_of(*runs))
    low, high = wilson_interval(k, n)
    return f"{round(100 * k / n)} %" + (f" [{round(100 * low)}, {round(100 * high)}]" if interval else "")


def reach_at(run: str, seed: int, key: str, scale: float = 1.0, digits: int = 0) -> str:
    """A seed file's value at the evaluation that reached (``steps``, ``score``, ``cpu_s``), times ``scale``:
    ``reach_at('2026-12-19_head_to_head/i2nac_recommended_vec', 0, 'steps', 1e-6, 1)``: ``1.3``."""
    (found,) = _seed_files(*_run(run), [seed])
    if not found["reached"]:
        raise ValueError(f"{run} seed {seed} did not reach")
    return f"{found['at'][key] * scale:.{digits}f}"


def brackets(folder: str, contender: str) -> dict[str, Any]:
    """A contender's time to 0.8 bracketed by its evaluations, over all its seed files: per ``cpu_s`` and
    ``steps`` the medians of the last evaluation below 0.8 before the reaching one (0 when it reached at the first)
    and of the reaching one (an unreached seed is +inf at both ends), and ``eval_every``."""
    ends: dict[str, tuple[list[float], list[float]]] = {key: ([], []) for key in ("cpu_s", "steps")}
    files = _seed_files(folder, contender)
    for run in files:
        if not run["reached"]:
            for low, high in ends.values():
                low.append(math.inf)
                high.append(math.inf)
            continue
        evaluations = run["evaluations"]
        k = [e["steps"] for e in evaluations].index(run["at"]["steps"])
        below = max([e["score"] for e in evaluations[:k]], default=-math.inf)
        if not evaluations[k]["score"] >= 0.8 > below or evaluations[k]["cpu_s"] != run["at"]["cpu_s"]:
            raise ValueError(f"{folder}/{contender} seed {run['seed']}: its reaching evaluation is not the first ≥ 0.8")
        before = evaluations[k - 1] if k else {"cpu_s": 0.0, "steps": 0}
        for key, (low, high) in ends.items():
            low.append(before[key])
            high.append(evaluations[k][key])
    out: dict[str, Any] = {key: (statistics.median(lo), statistics.median(hi)) for key, (lo, hi) in ends.items()}
    out["eval_every"] = files[0]["eval_every"]
    out["seeds"] = len(files)
    return out


def bracket_row(folder: str, contender: str) -> str:
    """The bracket table's cells after the label: evaluated every | median CPU s, bracketed | median env steps,
    bracketed: ``50,000 | 31.4 – 61.5 | 50,000 – 100,000`` (CPU s to 2 decimals below 10)."""
    b = brackets(folder, contender)
    (c0, c1), (s0, s1) = b["cpu_s"], b["steps"]
    digits = 2 if c1 < 10 else 1
    return f"{b['eval_every']:,} | {c0:.{digits}f} – {c1:.{digits}f} | {s0:,.0f} – {s1:,.0f}"


def bracket_ratio(folder: str, a: str, b: str, end: str) -> str:
    """What the brackets allow of ``a``'s median CPU s over ``b``'s: ``'low'`` (a's lower end over b's upper),
    ``'high'`` (a's upper over b's lower) or ``'upper'`` (the upper ends): ``0.46``."""
    (a0, a1), (b0, b1) = brackets(folder, a)["cpu_s"], brackets(folder, b)["cpu_s"]
    ratio = {"low": a0 / b1, "high": a1 / b0, "upper": a1 / b1}[end]
    return f"{ratio:.2f}"


# --- the guide's benchmarks ---------------------------------------------------------------------------------------


def speed(file: str, algorithm: str) -> str:
    """An algorithm's median env steps/s in a speed file, to the hundred: ``32,600``."""
    return f"{round(_json(BENCH / file)['algorithms'][algorithm]['steps_per_s_median'], -2):,.0f}"


def speed_minutes(file: str, algorithm: str, steps: int) -> str:
    """The minutes ``steps`` env steps take at a speed file's median: ``1.5``."""
    return f"{steps / _json(BENCH / file)['algorithms'][algorithm]['steps_per_s_median'] / 60:.1f}"


def learning(file: str, algorithm: str, key: str = "eval_reward_per_step", digits: int = 2) -> str:
    """The mean over a learning file's runs of an algorithm's ``key``, signed: ``−0.07``."""
    return signed(float(np.mean([r[key] for r in _json(BENCH / file)["algorithms"][algorithm]["runs"]])), digits)


def learning_steps(file: str) -> str:
    """A learning file's env steps per run, in thousands: ``300k``."""
    steps = _json(BENCH / file)["steps"]
    if steps % 1000:
        raise ValueError(f"{file}: {steps} steps")
    return f"{steps // 1000}k"
