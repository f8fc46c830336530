"""Paired NTD vs I2NAC (beta = alpha) per (alpha, alpha_v, alpha_theta) triple, from two stores' sets.csv.

Both stores were run by the compiled engine, whose runs of one step-size triple and repetition share theta0,
episode starts and noise across algorithms (common random numbers), so each triple is a paired comparison.

    python docs/results/ntd_vs_i2nac_beta_alpha_r10_e2000/paired.py NTD_SETS_CSV I2NAC_SETS_CSV
"""

from __future__ import annotations

import csv
import json
import math
import sys

import numpy as np


def load(path: str) -> dict[tuple[float, float, float], dict]:
    out = {}
    for row in csv.DictReader(open(path)):
        key = (float(row["alpha"]), float(row["alpha_v"]), float(row["alpha_theta"]))
        out[key] = {"divergent": row["divergent"] == "True", "final": float(row["final_reward"])}
    return out


def sign_test_p(wins: int, losses: int) -> float:
    """Two-sided exact sign test (ties dropped)."""
    n = wins + losses
    k = min(wins, losses)
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2**n) if n else 1.0


def main() -> None:
    ntd, i2nac = load(sys.argv[1]), load(sys.argv[2])
    keys = sorted(set(ntd) & set(i2nac))
    both = [k for k in keys if not ntd[k]["divergent"] and not i2nac[k]["divergent"]]
    diff = np.array([i2nac[k]["final"] - ntd[k]["final"] for k in both])
    wins, losses = int((diff > 0).sum()), int((diff < 0).sum())
    rng = np.random.default_rng(0)
    boot = [rng.choice(diff, diff.size).mean() for _ in range(10_000)] if diff.size else [np.nan]
    out = {
        "triples": len(keys),
        "ntd_divergent": sum(ntd[k]["divergent"] for k in keys),
        "i2nac_divergent": sum(i2nac[k]["divergent"] for k in keys),
        "only_ntd_divergent": sum(ntd[k]["divergent"] and not i2nac[k]["divergent"] for k in keys),
        "only_i2nac_divergent": sum(i2nac[k]["divergent"] and not ntd[k]["divergent"] for k in keys),
        "both_survive": len(both),
        "i2nac_higher": wins,
        "ntd_higher": losses,
        "sign_test_p": sign_test_p(wins, losses),
        "mean_final_difference_i2nac_minus_ntd": float(diff.mean()) if diff.size else None,
        "bootstrap_95ci": [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))],
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
