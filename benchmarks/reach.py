"""How many runs of each set of a results store learn to swing up and balance, and how soon.

For every hyperparameter set of a store (``i2nac-sweep run``'s folder): the runs whose training reward (the
trailing mean over ``--window`` episodes of the average reward per step, exploration noise and random starts
included) reaches ``--threshold``, the median episode at which they first do, and the set's mean final reward
(last 10 % of episodes, as the report's). A run that diverged does not reach after its divergence.

This is the store's proxy for the race (``benchmarks/race.py``), which evaluates the deterministic policy
instead: the training reward of a balancing run is lower than its deterministic evaluation (noise), so a
threshold of 0.8 here is the stricter test.

Prints a markdown table (best sets first), then the best neighbourhoods (:func:`neighbourhoods`: each set's
runs pooled with its grid neighbours'), and with ``--json`` writes both.

    python benchmarks/reach.py results/swingup_r10_e3000 [--threshold 0.8] [--window 100] [--json reach.json]
    python benchmarks/reach.py --union a/reach.json b/reach.json    # neighbourhoods over several grids
    python benchmarks/reach.py --compare a/reach.json --to b/reach.json c/reach.json   # paired, run by run
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any

import numpy as np

from sb3_i2nac.sweep.grid import parse_grid
from sb3_i2nac.sweep.report import set_summaries, trailing_mean
from sb3_i2nac.sweep.stats import sign_test_p
from sb3_i2nac.sweep.store import load_results


def reach(store: str | Path, threshold: float = 0.8, window: int = 100) -> list[dict[str, Any]]:
    """Per set (the report's :func:`~sb3_i2nac.sweep.report.set_summaries`, for its step sizes, diverged runs and
    final reward): each run's first episode whose trailing ``window``-episode mean reaches ``threshold``."""
    results = load_results(store)
    grid = parse_grid(results["config"])
    members: dict[int, list[int]] = {}
    for row, run in enumerate(results["runs"]):
        members.setdefault(int(run) // grid.runs, []).append(row)
    rows = []
    for summary in set_summaries(grid, results):
        firsts = []
        for row in members[summary["set"]]:
            # nan from a divergence on: the trailing mean is nan there (never reached after it)
            smooth = trailing_mean(results["rewards"][row], window)[window - 1 :]  # full windows only
            hit = np.flatnonzero(np.nan_to_num(smooth, nan=-np.inf) >= threshold) + window - 1
            firsts.append(int(hit[0]) + 1 if hit.size else None)
        reached = [f for f in firsts if f is not None]
        final = summary["final_reward"]  # nan for a set with a diverged run
        rows.append(
            {
                **{key: summary[key] for key in ("set", "algorithm", "alpha", "alpha_v", "alpha_theta", "beta")},
                "runs": len(firsts),
                "reached": len(reached),
                "median_episode_reached": statistics.median(reached) if reached else None,
                "diverged_runs": summary["diverged_runs"],
                "final_reward": final if np.isfinite(final) else None,
                "first_episode_reached": firsts,
            }
        )
    rows.sort(key=lambda r: (-r["reached"], r["median_episode_reached"] or np.inf))
    return rows


STEP_KEYS = ("alpha", "alpha_v", "alpha_theta")


def neighbourhoods(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per set, its runs pooled with those of its grid neighbours: the sets of the same algorithm whose
    (alpha, alpha_v, alpha_theta) are each at most one grid value away (a 3x3x3 block, cut at the grid's
    edges; the set itself included): how many of the pooled runs reach, the median episode of those that do,
    and the number of sets pooled. A setting chosen by this is good over a neighbourhood, not one lucky set."""
    axes = {  # per algorithm, the grid values of each step size, sorted
        algorithm: {key: sorted({q[key] for q in rows if q["algorithm"] == algorithm}) for key in STEP_KEYS}
        for algorithm in {q["algorithm"] for q in rows}
    }
    position = [tuple(axes[q["algorithm"]][key].index(q[key]) for key in STEP_KEYS) for q in rows]
    out = []
    for r, here in zip(rows, position, strict=True):
        near = [q for q, there in zip(rows, position, strict=True) if q["algorithm"] == r["algorithm"]
                and max(abs(a - b) for a, b in zip(here, there, strict=True)) <= 1]  # fmt: skip
        firsts = [f for q in near for f in q["first_episode_reached"]]
        reached = [f for f in firsts if f is not None]
        out.append(
            {
                **{key: r[key] for key in ("set", "algorithm", "alpha", "alpha_v", "alpha_theta", "beta")},
                "sets": len(near),
                "runs": len(firsts),
                "reached": len(reached),
                "fraction_reached": len(reached) / len(firsts),
                "median_episode_reached": statistics.median(reached) if reached else None,
                "diverged_runs": sum(q["diverged_runs"] for q in near),
            }
        )
    out.sort(key=lambda r: (-r["fraction_reached"], r["median_episode_reached"] or np.inf))
    return out


def neighbourhood_table(rows: list[dict[str, Any]], top: int = 10) -> str:
    lines = [
        "| algorithm | alpha | alpha_v | alpha_theta | sets pooled | pooled runs reaching | median episode | "
        "diverged runs |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows[:top]:
        median = "—" if r["median_episode_reached"] is None else f"{r['median_episode_reached']:g}"
        lines.append(
            f"| {r['algorithm']} | {r['alpha']:g} | {r['alpha_v']:g} | {r['alpha_theta']:g} | {r['sets']} | "
            f"{r['reached']}/{r['runs']} ({100 * r['fraction_reached']:.0f} %) | {median} | {r['diverged_runs']} |"
        )
    return "\n".join(lines)


def table(rows: list[dict[str, Any]], threshold: float, window: int) -> str:
    lines = [
        f"| algorithm | alpha | alpha_v | alpha_theta | beta | runs reaching {threshold} ({window}-episode mean) "
        "| median episode | diverged runs | mean final reward |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        median = "—" if r["median_episode_reached"] is None else f"{r['median_episode_reached']:g}"
        final = "—" if r["final_reward"] is None else f"{r['final_reward']:.3f}"
        lines.append(
            f"| {r['algorithm']} | {r['alpha']:g} | {r['alpha_v']:g} | {r['alpha_theta']:g} | {r['beta']:g} | "
            f"{r['reached']}/{r['runs']} | {median} | {r['diverged_runs']} | {final} |"
        )
    return "\n".join(lines)


def set_key(row: dict[str, Any]) -> tuple:
    """A set's identity across grids: algorithm, beta and step sizes (by the grid's keys: the same runs)."""
    return (row["algorithm"], row["beta"], *(row[k] for k in STEP_KEYS))


def union(paths: list[Path]) -> list[dict[str, Any]]:
    """The sets of several ``--json`` files as one grid (for :func:`neighbourhoods`); a set in more than one
    file (the same algorithm and step sizes: the same runs, by the grid's keys) must have the same results."""
    rows: dict[tuple, dict[str, Any]] = {}
    for path in paths:
        for r in json.loads(Path(path).read_text())["sets"]:
            key = set_key(r)
            if key in rows and rows[key]["first_episode_reached"] != r["first_episode_reached"]:
                raise ValueError(f"{path}: set {key} differs from the same set in an earlier file")
            rows[key] = r
    return list(rows.values())


def pairs(a_rows: list[dict[str, Any]], b_rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Run by run, the sets two groups of grids share (the same algorithm, beta and step sizes: the same theta0,
    starts and noise by the grid's keys, e.g. a constant and a ramped policy step): per set and in total, how
    many runs reach in both, in A only, in B only, in neither; the sign test of B-only against A-only runs; and
    the median of (B's first episode - A's) over runs that reach in both."""
    b_of = {set_key(r): r for r in b_rows}
    sets, totals, gaps = [], {"both": 0, "a_only": 0, "b_only": 0, "neither": 0}, []
    for a in sorted(a_rows, key=set_key):
        b = b_of.get(set_key(a))
        if b is None:
            continue
        if len(a["first_episode_reached"]) != len(b["first_episode_reached"]):
            raise ValueError(f"set {set_key(a)}: {len(a['first_episode_reached'])} runs in A, "
                             f"{len(b['first_episode_reached'])} in B")  # fmt: skip
        row = {"both": 0, "a_only": 0, "b_only": 0, "neither": 0}
        for fa, fb in zip(a["first_episode_reached"], b["first_episode_reached"], strict=True):
            row["both" if fa and fb else "a_only" if fa else "b_only" if fb else "neither"] += 1
            if fa and fb:
                gaps.append(fb - fa)
        for name, count in row.items():
            totals[name] += count
        sets.append({**{k: a[k] for k in ("algorithm", "alpha", "alpha_v", "alpha_theta", "beta")}, **row,
                     "a_reached": a["reached"], "b_reached": b["reached"],
                     "a_median_episode": a["median_episode_reached"],
                     "b_median_episode": b["median_episode_reached"]})  # fmt: skip
    if not sets:
        raise ValueError("the two groups share no set")
    return {"sets": sets, "totals": totals, "sign_test_p": sign_test_p(totals["b_only"], totals["a_only"]),
            "median_episode_gap_both": statistics.median(gaps) if gaps else None}  # fmt: skip


def pairs_table(result: dict[str, Any]) -> str:
    lines = [
        "| algorithm | alpha | alpha_v | alpha_theta | A reach | B reach | both | A only | B only | neither | "
        "A median episode | B median episode |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["sets"]:
        med = ["—" if m is None else f"{m:g}" for m in (r["a_median_episode"], r["b_median_episode"])]
        lines.append(
            f"| {r['algorithm']} | {r['alpha']:g} | {r['alpha_v']:g} | {r['alpha_theta']:g} | {r['a_reached']} | "
            f"{r['b_reached']} | {r['both']} | {r['a_only']} | {r['b_only']} | {r['neither']} | {med[0]} | {med[1]} |"
        )
    t, gap = result["totals"], result["median_episode_gap_both"]
    runs = sum(t.values())
    lines.append(
        f"\n{len(result['sets'])} shared sets, {runs} paired runs: A reaches in {t['both'] + t['a_only']}, B in "
        f"{t['both'] + t['b_only']}; both {t['both']}, A only {t['a_only']}, B only {t['b_only']}, neither "
        f"{t['neither']} (sign test of B only vs A only: p = {result['sign_test_p']:.2g}); runs reaching in both: "
        f"median of B's first episode - A's = {'—' if gap is None else f'{gap:g}'}."
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("store", nargs="?", help="a results store (or --union)")
    parser.add_argument(
        "--union", type=Path, nargs="+", default=None,
        help="instead of a store: --json files of several grids, pooled for the neighbourhoods",
    )  # fmt: skip
    parser.add_argument("--compare", type=Path, nargs="+", default=None, help="--json files of group A (pooled)")
    parser.add_argument("--to", type=Path, nargs="+", default=None, help="--json files of group B, paired with A")
    parser.add_argument("--threshold", type=float, default=0.8)
    parser.add_argument("--window", type=int, default=100)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.window < 1:
        parser.error("--window must be >= 1")
    if args.compare or args.to:
        if not (args.compare and args.to):
            parser.error("--compare and --to go together")
        print(f"A: {', '.join(map(str, args.compare))}\nB: {', '.join(map(str, args.to))}\n")
        print(pairs_table(pairs(union(args.compare), union(args.to))))
        return
    if args.union:
        rows = union(args.union)
        print(f"Neighbourhoods over {len(rows)} sets of {', '.join(map(str, args.union))}:\n")
        print(neighbourhood_table(neighbourhoods(rows), top=15))
        return
    if args.store is None:
        parser.error("give a store, or --union with --json files")
    rows = reach(args.store, args.threshold, args.window)
    near = neighbourhoods(rows)
    if args.json:
        args.json.write_text(json.dumps({"store": str(args.store), "threshold": args.threshold,
                                         "window": args.window, "sets": rows, "neighbourhoods": near},
                                        indent=2) + "\n")  # fmt: skip
    print(table(rows, args.threshold, args.window))
    print(f"\nNeighbourhoods (each set's runs pooled with its grid neighbours'; best {min(10, len(near))}):\n")
    print(neighbourhood_table(near))


if __name__ == "__main__":
    main()
