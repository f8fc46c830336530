"""The paper's Table 1 and figures in docs/results, and the statistics the results index states: every number
recomputed from the committed sets.csv files (and the compare options that write them, on committed data)."""

from __future__ import annotations

import csv
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from sb3_i2nac.sweep.cli import main as cli_main
from sb3_i2nac.sweep.compare import (
    BY_STEP_SIZE_COLUMNS,
    DIVERGED_COLOURS,
    HEATMAP_RANGE,
    _heat_row,
    comparison_pairs,
    divergence_by_step_size,
    paired,
    parse_slice,
    run_noise,
    slice_name,
    write_comparison,
)
from sb3_i2nac.sweep.figures import slug
from sb3_i2nac.sweep.plateaus import plateau_block
from sb3_i2nac.sweep.rows import block_layout, by_group, read_sets_csv, triple
from sb3_i2nac.sweep.stats import Z95
from sb3_i2nac.sweep.tables import TABLE1_COLUMNS, table1

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
INDEX = RESULTS / "README.md"
#: each Table 1 folder and the committed part folders it is made of, in its command's order
TABLE1_FOLDERS = {
    "table1_r10_e8000": [
        "ntd_r10_e8000",
        "i2nac_beta_alpha_r10_e8000",
        "i2nac_beta_2alpha_r10_e8000",
        "i2nac_beta_10alpha_r10_e8000",
        "i2nac_beta_1_r10_e8000",
    ],
    "table1_implicit_critic_r10_e8000": ["ntd_implicit_r10_e8000", "i2nac_implicit_beta_alpha_r10_e8000"],
}
#: the (alpha_v, alpha_theta) slices both folders draw
SLICES = ((5e-3, 5e-6), (5e-3, 5e-5))
#: a Table 1 row's name in the folders' READMEs
ROW_NAMES = {
    "NTD": "NTD",
    "I2NAC beta=alpha": "I2NAC β = α",
    "I2NAC beta=2alpha": "I2NAC β = 2α",
    "I2NAC beta=10alpha": "I2NAC β = 10α",
    "I2NAC beta=1": "I2NAC β = 1",
    "I2NAC (all beta)": "I2NAC, the four β rules pooled",
    "NTD+implicit critic": "NTD + implicit critic",
    "I2NAC+implicit critic beta=alpha": "I2NAC + implicit critic, β = α",
}


def _flat(path: Path) -> str:
    """The text a reader sees, whitespace collapsed: the docs' render markers (tools/render_docs.py) removed."""
    return " ".join(re.sub(r"<!--\{.*?\}-->", "", path.read_text(), flags=re.S).split())


def _signed(x: float, digits: int = 3) -> str:
    """``+0.429`` / ``−0.008`` (a minus sign, as the READMEs write it)."""
    return f"{x:+.{digits}f}".replace("-", "−")


def _minus(x: float, digits: int = 2) -> str:
    return f"{x:.{digits}f}".replace("-", "−")


def _p(p: float) -> str:
    return f"p = {p:.2g}".replace("e-0", "e-")


def _rows(folder: str) -> list[dict]:
    return read_sets_csv(RESULTS / folder / "sets.csv")


def _by_triple(folder: str, algorithm: str | None = None) -> dict:
    return {triple(r): r for r in _rows(folder) if algorithm is None or r["algorithm"] == algorithm}


def _pairs(folder: str) -> dict[tuple[str, str], dict]:
    return {(p["a"], p["b"]): p for p in json.loads((RESULTS / folder / "paired.json").read_text())["paired"]}


def _raw_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("folder", sorted(TABLE1_FOLDERS))
def test_table1_folder_is_its_parts_recomputed(folder):
    """table1.csv, sets.csv, divergence_by_step_size.csv and every pair of paired.json are what the report's and
    compare's functions give from the part folders' committed sets.csv; its README's command names those parts
    with --paper and both slices, and every figure it links is there."""
    parts = [f"docs/results/{name}" for name in TABLE1_FOLDERS[folder]]
    out = RESULTS / folder
    summary = json.loads((out / "paired.json").read_text())
    assert summary["stores"] == sorted(parts)
    rows = [r for part in TABLE1_FOLDERS[folder] for r in _rows(part)]
    table = table1(rows, 100)
    committed = _raw_csv(out / "table1.csv")
    assert [{k: str(t[k]) for k in TABLE1_COLUMNS} for t in table] == committed
    joined = [{"store": part, **raw} for part in parts for raw in _raw_csv(ROOT / part / "sets.csv")]
    assert _raw_csv(out / "sets.csv") == joined
    groups = by_group(rows)
    assert _raw_csv(out / "divergence_by_step_size.csv") == [
        {k: str(t[k]) for k in BY_STEP_SIZE_COLUMNS} for t in divergence_by_step_size(groups)
    ]
    expected = [{"kind": k, "a": a, "b": b, **paired(groups[a], groups[b], 10)} for k, a, b in comparison_pairs(groups)]
    assert summary["paired"] == json.loads(json.dumps(expected))
    block = re.search(r"```bash\n(.*?)```", (out / "README.md").read_text(), re.S)[1]
    command = " ".join(block.replace("\\\n", " ").split())
    assert command.startswith("i2nac-sweep compare " + " ".join(parts) + f" --out docs/results/{folder} --paper")
    assert "--slice alpha_v=5e-3 alpha_theta=5e-6 --slice alpha_v=5e-3 alpha_theta=5e-5" in command
    names = [f"curves_blocks_{slug(name)}.png" for name in groups] + ["divergence_by_step_size.png", "heatmaps.png"]
    names += [f"heatmap_{slug(name)}.png" for name in groups] + [f"{slice_name(*s)}.png" for s in SLICES]
    assert all((out / name).stat().st_size > 0 for name in names)


def table1_readme_lines(folder: str) -> list[str]:
    """A Table 1 folder README's table rows, from its committed table1.csv."""
    lines = []
    for t in _raw_csv(RESULTS / folder / "table1.csv"):
        n, k = int(t["sets"]), int(t["divergent_sets"])
        rate = f"{k}: {100 * k / n:.1f} % [{100 * float(t['rate_low']):.1f}, {100 * float(t['rate_high']):.1f}]"
        lines.append(
            f"| {ROW_NAMES[t['group']]} | {n} | {rate} | {t['diverged_in_warmup']} / {t['diverged_after']} | "
            f"{t['first_w']} / {t['first_theta']} / {t['first_v']} |"
        )
    return lines


def _slice_sentence(groups: dict, name: str, alpha_v: float, alpha_theta: float) -> str:
    rows = [r for r in groups[name] if r["alpha_v"] == alpha_v and r["alpha_theta"] == alpha_theta]
    alive = [r["final_reward"] for r in rows if not r["divergent"]]
    assert len(rows) == 7
    return (
        f"divergent at {sum(r['divergent'] for r in rows)} of the 7 α, the others ending {_minus(min(alive))} to "
        f"{_minus(max(alive))}"
    )


def _per_value(table: list[dict], group: str, key: str) -> dict[float, int]:
    """Divergent sets per value of one step size (of 49 each), from divergence_by_step_size.csv."""
    mine = [t for t in table if t["group"] == group and t["step_size"] == key]
    assert {t["sets"] for t in mine} == {"49"}
    return {float(t["value"]): int(t["divergent_sets"]) for t in mine}


def test_table1_readme_recomputed():
    """docs/results/table1_r10_e8000/README.md: its rows, the beta rules' identical divergence and why, NTD's by
    step size, the slices, the pairs it quotes and what its statistics section states, from committed files."""
    folder = "table1_r10_e8000"
    text, flat = (RESULTS / folder / "README.md").read_text(), _flat(RESULTS / folder / "README.md")
    for line in table1_readme_lines(folder):
        assert line in text, line
    rows = _rows(folder)
    assert f"`sets.csv`: the {len(rows)} sets of the five groups" in flat
    groups = by_group(rows)
    rules = [{triple(r): r for r in groups[f"I2NAC beta={rule}"]} for rule in ("alpha", "2alpha", "10alpha", "1")]
    divergent = [{t for t, r in rule.items() if r["divergent"]} for rule in rules]
    assert all(d == {t for t in rules[0] if t[1] >= 1e-2} for d in divergent) and len(divergent[0]) == 147
    for t in divergent[0]:  # first in warm-up, at one episode for every rule, never by w (theta is frozen there)
        assert (
            len({rule[t]["first_diverged_episode"] for rule in rules}) == 1
            and rules[0][t]["first_diverged_episode"] < 100
        )
        assert all(set(rule[t]["diverged_quantities"]) <= {"v", "theta"} for rule in rules)
    table = _raw_csv(RESULTS / folder / "divergence_by_step_size.csv")
    for rule in ("alpha", "2alpha", "10alpha", "1"):
        name = f"I2NAC beta={rule}"
        by_v = _per_value(table, name, "alpha_v")
        assert by_v == {v: 49 if v >= 1e-2 else 0 for v in by_v}
        assert (
            set(_per_value(table, name, "alpha").values())
            == set(_per_value(table, name, "alpha_theta").values())
            == {21}
        )
    assert (
        "(α_v ≥ 1e-2: 49 of 49 sets at each, 0 of 49 at each α_v below), hence 21 of 49 at every value of α and of α_θ"
        in flat
    )
    assert "**This follows by construction**" in flat and "β enters only eq. 9's step of `w`" in flat
    by_alpha, by_v = _per_value(table, "NTD", "alpha"), _per_value(table, "NTD", "alpha_v")
    assert all(by_alpha[a] == 49 for a in by_alpha if a >= 5e-2) and all(by_v[v] == 49 for v in by_v if v >= 1e-2)
    low_a = [by_alpha[a] for a in by_alpha if a < 5e-2]
    low_v = [by_v[v] for v in by_v if v < 1e-2]
    assert (
        f"below, {min(low_a)}–{max(low_a)} of 49 sets per α value and {min(low_v)}–{max(low_v)} of 49 per α_v value"
        in flat
    )
    (ntd,) = [t for t in _raw_csv(RESULTS / folder / "table1.csv") if t["group"] == "NTD"]
    assert f"{ntd['diverged_in_warmup']} of its {ntd['divergent_sets']} divergent sets diverge in the warm-up" in flat
    assert f"{ntd['diverged_after']} after it (the paper's Remark 1)" in flat
    for alpha_v, alpha_theta in SLICES:
        for name, words in (("NTD", "NTD"), ("I2NAC beta=alpha", "I2NAC β = α")):
            assert f"{words}: {_slice_sentence(groups, name, alpha_v, alpha_theta)}" in flat, (
                alpha_v,
                alpha_theta,
                name,
            )
    pairs = _pairs(folder)
    p = pairs["NTD", "I2NAC beta=alpha"]
    low, high = p["mean_b_minus_a_95ci"]
    assert (
        f"Where both survive ({p['both_survive']} triples), NTD against I2NAC β = α: I2NAC ends higher in "
        f"{p['b_higher']} ({_p(p['sign_test_p'])}), by a mean {_signed(p['mean_b_minus_a'])} [{_signed(low)}, "
        f"{_signed(high)}], median {_signed(p['median_b_minus_a'])}, beyond its own run noise in "
        f"{p['b_higher_beyond_run_noise']} triples (NTD in {p['a_higher_beyond_run_noise']})"
    ) in flat
    q = pairs["NTD", "I2NAC beta=1"]
    assert (
        f"{q['b_higher']} / {q['a_higher']} ({_p(q['sign_test_p'])}), mean {_signed(q['mean_b_minus_a'])}, median "
        f"{_signed(q['median_b_minus_a'])}, beyond run noise {q['b_higher_beyond_run_noise']} / "
        f"{q['a_higher_beyond_run_noise']}"
    ) in flat
    assert q["sign_test_p"] > 0.05
    # statistics: the seed-1 replication, the ties, Bonferroni over the folder's 10 pairs
    seed0 = {a: _by_triple(f) for a, f in (("NTD", "ntd_r10_e2000"), ("I2NAC", "i2nac_beta_alpha_r10_e2000"))}
    seed1 = {a: _by_triple("seed1_r10_e2000", a) for a in ("NTD", "I2NAC")}
    counts = {a: [sum(r["divergent"] for r in g[a].values()) for g in (seed0, seed1)] for a in seed0}
    assert (
        f"NTD's divergent sets are {counts['NTD'][0]} under seed 0 and {counts['NTD'][1]} under seed 1, I2NAC's "
        f"{counts['I2NAC'][0]} and {counts['I2NAC'][1]}" in flat
    )
    assert {t for t, r in seed1["I2NAC"].items() if r["divergent"]} == divergent[0]
    t = pairs["I2NAC beta=10alpha", "I2NAC beta=1"]
    ties = t["both_survive"] - t["b_higher"] - t["a_higher"]
    tied = [
        x
        for x in rules[2]
        if not rules[2][x]["divergent"] and rules[2][x]["final_reward"] == rules[3][x]["final_reward"]
    ]
    assert f"β = 10α against β = 1 has {ties} ties" in flat and len(tied) == ties and {x[0] for x in tied} == {0.1}
    assert len(pairs) == 10 and "Their family here is the 10 pairs of `table1.md`" in flat
    above = {k for k, p in pairs.items() if p["sign_test_p"] >= 0.05 / len(pairs)}
    assert above == {("I2NAC beta=2alpha", "I2NAC beta=10alpha"), ("NTD", "I2NAC beta=1")}
    assert (
        "2α against 10α (p = 0.0081, whose mean difference's interval holds 0) and NTD against β = 1 (p = 0.077)"
        in flat
    )
    low, high = pairs["I2NAC beta=2alpha", "I2NAC beta=10alpha"]["mean_b_minus_a_95ci"]
    assert low < 0 < high
    assert f"colour = final reward on {_minus(HEATMAP_RANGE[0], 1)} to {HEATMAP_RANGE[1]:g}" in flat


def test_table1_implicit_critic_readme_recomputed():
    """docs/results/table1_implicit_critic_r10_e8000/README.md, from its committed files."""
    folder = "table1_implicit_critic_r10_e8000"
    text, flat = (RESULTS / folder / "README.md").read_text(), _flat(RESULTS / folder / "README.md")
    for line in table1_readme_lines(folder):
        assert line in text, line
    rows = _rows(folder)
    groups = by_group(rows)
    assert f"`sets.csv` (the {len(rows)} sets" in flat
    i2nac = groups["I2NAC+implicit critic beta=alpha"]
    assert not any(r["divergent"] or r["diverged_runs"] for r in i2nac) and "none of its 3430 runs diverges" in flat
    table = _raw_csv(RESULTS / folder / "divergence_by_step_size.csv")
    by_alpha, by_v = (_per_value(table, "NTD+implicit critic", key) for key in ("alpha", "alpha_v"))
    assert all(by_alpha[a] == 49 for a in by_alpha if a >= 5e-2) and by_alpha[1e-4] == 1
    assert f"per α_v value {min(by_v.values())}–{max(by_v.values())} of 49 sets diverge whatever α_v is" in flat
    ntd = groups["NTD+implicit critic"]
    assert not any("v" in r["diverged_quantities"] for r in ntd)
    late = [r for r in ntd if r["divergent"] and r["first_diverged_episode"] >= 100]
    runs = sum(sum(r["diverged_quantities"].values()) for r in late)
    theta = sum(r["diverged_quantities"].get("theta", 0) for r in late)
    assert f"mostly θ ({theta} of the {runs} runs that diverge there)" in flat
    assert all(set(r["diverged_quantities"]) == {"w"} for r in ntd if r["divergent"] and r not in late)
    (p,) = _pairs(folder).values()
    low, high = p["mean_b_minus_a_95ci"]
    assert (
        f"**Where both survive** ({p['both_survive']} triples): I2NAC ends higher in {p['b_higher']} "
        f"({_p(p['sign_test_p'])}), mean {_signed(p['mean_b_minus_a'])} [{_signed(low)}, {_signed(high)}], median "
        f"{_signed(p['median_b_minus_a'])}, beyond its own run noise in {p['b_higher_beyond_run_noise']} triples "
        f"(NTD in {p['a_higher_beyond_run_noise']})"
    ) in flat
    for alpha_v, alpha_theta in SLICES:
        for name, words in (("NTD+implicit critic", "NTD + implicit critic"),
                            ("I2NAC+implicit critic beta=alpha", "I2NAC + implicit critic β = α")):  # fmt: skip
            assert f"{words}: {_slice_sentence(groups, name, alpha_v, alpha_theta)}" in flat, (alpha_v, name)


def _recomputed_pair(a: dict, b: dict) -> tuple[float, int, int]:
    """The median of b − a where both survive, and how many differences exceed 1.96 standard errors from the two
    sets' sample s.d. (ddof 1, from sets.csv's population s.d.) over 10 runs, b higher / a higher."""
    both = [t for t in sorted(a) if not a[t]["divergent"] and not b[t]["divergent"]]
    diff = np.array([b[t]["final_reward"] - a[t]["final_reward"] for t in both])
    sample = [np.sqrt(a[t]["final_reward_std"] ** 2 * 10 / 9 + b[t]["final_reward_std"] ** 2 * 10 / 9) for t in both]
    z = diff / (np.array(sample) / np.sqrt(10))
    return float(np.median(diff)), int((z > Z95).sum()), int((z < -Z95).sum())


def test_results_index_statistics_recomputed():
    """docs/results/README.md: the medians and run-noise counts beside its means (recomputed from the sets.csv
    files and equal to paired.json's), the seed replication as the noise estimate, the family of its p-values,
    the best sets beside their seed-1 values, and the plateau counts of the horizon check."""
    flat = _flat(INDEX)
    quoted = {}
    for episodes in (8000, 2000):
        ntd, i2nac = _by_triple(f"ntd_r10_e{episodes}"), _by_triple(f"i2nac_beta_alpha_r10_e{episodes}")
        (p,) = _pairs(f"ntd_vs_i2nac_beta_alpha_r10_e{episodes}").values()
        median, higher, lower = _recomputed_pair(ntd, i2nac)
        assert (median, higher, lower) == (
            p["median_b_minus_a"],
            p["b_higher_beyond_run_noise"],
            p["a_higher_beyond_run_noise"],
        )
        quoted[episodes] = (_signed(median), higher, lower)
    (m8, h8, l8), (m2, h2, l2) = quoted[8000], quoted[2000]
    assert f"(the same folder; median {m8}, beyond its own run noise in {h8} triples, NTD in {l8})" in flat
    assert f"(median {m2}, beyond run noise {h2} / {l2})" in flat
    assert f"(bootstrap over triples; median {m8})" in flat and f"(median {m2}: most triples differ" in flat
    rules = _pairs("i2nac_beta_rules_r10_e8000")
    medians = [_signed(rules["I2NAC beta=alpha", f"I2NAC beta={r}"]["median_b_minus_a"]) for r in ("2alpha", "10alpha")]
    assert f"(medians {medians[0]} and {medians[1]})" in flat
    # the seed-to-seed replication as the noise estimate
    seed0 = {a: _by_triple(f) for a, f in (("NTD", "ntd_r10_e2000"), ("I2NAC", "i2nac_beta_alpha_r10_e2000"))}
    seed1 = {a: _by_triple("seed1_r10_e2000", a) for a in ("NTD", "I2NAC")}
    n = {a: [sum(r["divergent"] for r in g[a].values()) for g in (seed0, seed1)] for a in seed0}
    (p1,) = _pairs("ntd_vs_i2nac_beta_alpha_seed1_r10_e2000").values()
    (p0,) = _pairs("ntd_vs_i2nac_beta_alpha_r10_e2000").values()
    assert (
        f"NTD's divergent sets are {n['NTD'][0]} (seed 0) and {n['NTD'][1]} (seed 1), I2NAC's {n['I2NAC'][0]} and "
        f"{n['I2NAC'][1]}, and where both survive I2NAC ends higher by {_signed(p0['mean_b_minus_a'])} and "
        f"{_signed(p1['mean_b_minus_a'])}" in flat
    )
    # the p-values' family: the 8 pairs the index quotes a p-value for, Holm and Bonferroni over them
    family = [
        _pairs("ntd_vs_i2nac_beta_alpha_r10_e8000")["NTD", "I2NAC beta=alpha"],
        _pairs("ntd_vs_i2nac_beta_alpha_r10_e2000")["NTD", "I2NAC beta=alpha"],
        *(rules["I2NAC beta=alpha", f"I2NAC beta={r}"] for r in ("2alpha", "10alpha", "1")),
        rules["I2NAC beta=2alpha", "I2NAC beta=10alpha"],
        _pairs("i2nac_td_vs_implicit_critic_beta_alpha_r10_e8000")[
            "I2NAC beta=alpha", "I2NAC+implicit critic beta=alpha"
        ],
        _pairs("ntd_implicit_critic_pairs_r10_e8000")["NTD+implicit critic", "I2NAC+implicit critic beta=alpha"],
    ]
    ps = sorted(p["sign_test_p"] for p in family)
    assert set(re.findall(r"p = ([0-9.e-]+\d)", flat)) == {_p(p)[4:] for p in ps} and len(set(ps)) == 8
    assert all(p * (len(ps) - i) < 0.05 for i, p in enumerate(ps))  # Holm's step-down keeps all
    assert [p for p in ps if p >= 0.05 / len(ps)] == [rules["I2NAC beta=2alpha", "I2NAC beta=10alpha"]["sign_test_p"]]
    assert f"Bonferroni (p < {0.05 / len(ps):g}) all but 10α against 2α ({_p(ps[-1])})" in flat
    assert "Holm's step-down over the 8 keeps all 8 below 0.05" in flat
    for pair in (family[5], family[6]):  # the two called exploratory: their intervals hold 0
        low, high = pair["mean_b_minus_a_95ci"]
        assert low < 0 < high and _p(pair["sign_test_p"]) in flat
    # the best sets: maxima over the surviving sets, with the same triples under seed 1
    slow = {a: _by_triple("seed1_theta_slow_r10_e8000", a) for a in ("NTD", "I2NAC")}
    best = []
    for name, folder in (("NTD", "ntd_r10_e8000"), ("I2NAC", "i2nac_beta_alpha_r10_e8000")):
        rows = _by_triple(folder)
        alive = [t for t in rows if not rows[t]["divergent"]]
        top = max(alive, key=lambda t, rows=rows: rows[t]["final_reward"])
        best.append((len(alive), rows[top]["final_reward"], slow[name][top]["final_reward"]))
    (n_a, f_a, s_a), (n_b, f_b, s_b) = best
    assert (
        f"NTD {f_a:.3f}, I2NAC {f_b:.3f} — each the maximum over its {n_a} / {n_b} surviving sets; the same triples "
        f"under seed 1 end at {s_a:.3f} and {s_b:.3f}" in flat
    )
    # the horizon check: the five best sets at 2000 of each group, run to 8000, and their top three
    groups = by_group(_rows("horizon_r10_e8000"))
    blocks, size = block_layout(8000)
    plateaus: dict[int, list] = {5: [], 3: []}
    for members in groups.values():
        ranked = sorted(members, key=lambda r: np.inf if r["divergent"] else -r["final_reward"])
        assert len(members) == 5 and all(not r["divergent"] for r in ranked[:3])
        for top in plateaus:
            for r in ranked[:top]:
                if not r["divergent"]:
                    first = plateau_block(np.array(r["blocks"]))
                    plateaus[top].append(None if first == blocks - 1 else first * size + 1)
    settle = {top: sorted(p for p in found if p is not None) for top, found in plateaus.items()}
    never = {top: sum(p is None for p in found) for top, found in plateaus.items()}
    assert len(plateaus[5]) == 33 and len(plateaus[3]) == 21
    assert (
        f"the {len(plateaus[5])} that survive settle from episodes {settle[5][0]}–{settle[5][-1]} and {never[5]} never "
        f"do (the top three of each group: {settle[3][0]}–{settle[3][-1]}, {never[3]} never)" in flat
    )
    assert (
        f"the {len(plateaus[5])} of them that survive stop improving (blocks of 800 episodes, 0.02 criterion) from "
        f"episodes {settle[5][0]}–{settle[5][-1]}, and {never[5]} never settle (the top three of each group: "
        f"{settle[3][0]}–{settle[3][-1]}, {never[3]} never)" in flat
    )
    assert "by construction" in flat and "**The paper's Table 1**" in flat


#: per-run episodes that the committed files do not hold (a later run in a set that had already diverged)
UNCHECKABLE = ("4056", "2133", "3129", "518", "5259", "2138", "2203", "3099", "6991", "2811", "3672", "4009", "7576")


def test_no_per_run_episode_the_committed_files_do_not_hold():
    """No README of docs/results quotes the episode of a run that diverged after another run of its set (sets.csv
    holds a set's first diverged episode only); what those READMEs say instead is recomputed: the sets in which
    runs diverged after episode 2000 for beta = alpha (its 8000- against its 2000-episode sets.csv), and which
    rules have a run diverged by theta, and where."""
    for path in [INDEX, *RESULTS.glob("*/README.md"), *RESULTS.glob("torch_engine/*/README.md")]:
        for number in UNCHECKABLE:
            assert not re.search(rf"(?<![\d.]){number}(?![\d.])", path.read_text()), (path.name, number)
    short, long = _by_triple("i2nac_beta_alpha_r10_e2000"), _by_triple("i2nac_beta_alpha_r10_e8000")
    later = {t: {q: n - short[t]["diverged_quantities"].get(q, 0) for q, n in long[t]["diverged_quantities"].items()}
             for t in long if long[t]["diverged_runs"] > short[t]["diverged_runs"]}  # fmt: skip
    later = {t: {q: n for q, n in changes.items() if n} for t, changes in later.items()}
    assert later == {(0.1, 0.01, 1e-4): {"theta": 1}, (0.05, 0.01, 5e-6): {"v": 1}, (5e-4, 0.01, 5e-5): {"v": 1}}
    assert all(long[t]["first_diverged_episode"] < 100 for t in later)
    text = _flat(RESULTS / "i2nac_beta_alpha_r10_e8000" / "README.md")
    assert "by θ in (0.1, 1e-2, 1e-4); by `v` in (0.05, 1e-2, 5e-6) and in (5e-4, 1e-2, 5e-5)" in text
    rules = {rule: _by_triple(f"i2nac_beta_{rule}_r10_e8000") for rule in ("alpha", "2alpha", "10alpha", "1")}
    theta = {rule: [t for t, r in rows.items() if "theta" in r["diverged_quantities"]] for rule, rows in rules.items()}
    assert theta == {"alpha": [(0.1, 0.01, 1e-4)], "2alpha": [(0.1, 0.01, 1e-4)], "10alpha": [], "1": []}
    assert "| the run that diverged by θ | in (0.1, 1e-2, 1e-4)" in _flat(
        RESULTS / "i2nac_beta_2alpha_r10_e8000" / "README.md"
    )
    assert "(β = α and β = 2α: one run each, in (0.1, 1e-2, 1e-4))" in _flat(
        RESULTS / "i2nac_beta_10alpha_r10_e8000" / "README.md"
    )


# --- what compare writes: its options on a part of the committed grid


@pytest.fixture(scope="module")
def parts(tmp_path_factory):
    """Two committed folders cut to alpha_theta 5e-5 and 5e-6 (98 sets each; their manifests' grids are whole,
    so compare warns that they are partly finished)."""
    root = tmp_path_factory.mktemp("paper")
    out = []
    for name in ("ntd_r10_e8000", "i2nac_beta_alpha_r10_e8000"):
        folder = root / name
        folder.mkdir()
        shutil.copy(RESULTS / name / "manifest.json", folder)
        rows = _raw_csv(RESULTS / name / "sets.csv")
        with open(folder / "sets.csv", "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(r for r in rows if float(r["alpha_theta"]) in (5e-5, 5e-6))
        out.append(folder)
    return out


def test_compare_paper_option_and_slices(parts, tmp_path):
    """--paper writes sets.csv, the block curves and the rate per step size; --slice a figure per slice; neither
    changes Table 1 or the pairs; a slice with no set, or a malformed one, is refused."""
    plain = write_comparison(parts, tmp_path / "plain")
    result = write_comparison(parts, tmp_path / "paper", paper=True, slices=[(5e-3, 5e-6)])
    assert result["table1"] == plain["table1"] and result["paired"] == plain["paired"]
    assert plain["paper_figures"] == [] and not (tmp_path / "plain" / "sets.csv").exists()
    names = sorted(Path(p).name for p in result["paper_figures"])
    assert names == sorted(["curves_blocks_NTD.png", "curves_blocks_I2NAC_beta-alpha.png",
                            "divergence_by_step_size.png", "slice_alpha_v-0.005_alpha_theta-5e-06.png"])  # fmt: skip
    assert len(_raw_csv(tmp_path / "paper" / "sets.csv")) == 196
    by_step = _raw_csv(tmp_path / "paper" / "divergence_by_step_size.csv")
    assert {r["sets"] for r in by_step if r["step_size"] == "alpha_theta"} == {"49"}
    assert {r["sets"] for r in by_step if r["step_size"] != "alpha_theta"} == {"14"}
    md = (tmp_path / "paper" / "table1.md").read_text()
    assert "## Divergent-set rate by step size" in md and "![slice_alpha_v-0.005_alpha_theta-5e-06]" in md
    assert "10 000 resamples, numpy default_rng seed 0" in md and "| median B - A |" in md
    args = ["compare", *map(str, parts), "--out", str(tmp_path / "cli"), "--paper"]
    assert cli_main([*args, "--slice", "alpha_theta=5e-5", "alpha_v=1e-3"]) == 0
    assert (tmp_path / "cli" / "slice_alpha_v-0.001_alpha_theta-5e-05.png").exists()
    assert cli_main([*args, "--slice", "alpha_v=1e-3", "alpha_theta=1e-7"]) == 2  # no set there
    with pytest.raises(SystemExit) as usage:
        cli_main([*args, "--slice", "alpha=1e-3", "alpha_theta=5e-5"])
    assert usage.value.code == 2
    for bad in (["alpha_v=1e-3"], ["alpha_v=1e-3", "alpha_v=1e-3"], ["alpha_v=x", "alpha_theta=1"]):
        with pytest.raises(ValueError, match="--slice"):
            parse_slice(bad)
    assert parse_slice(["alpha_theta=5e-6", "alpha_v=5e-3"]) == (5e-3, 5e-6)


def test_heat_map_marks_and_ticks(parts):
    """A divergent cell is grey with its diverged-run count if the set first diverged in the warm-up, orange if
    after; colours on the fixed range; alpha tick labels on the first panel only."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_sets_csv(parts[0] / "sets.csv")
    fig, axes = plt.subplots(1, 2)
    image = _heat_row(plt, axes, rows, 100)
    assert image.get_clim() == HEATMAP_RANGE
    thetas = sorted({r["alpha_theta"] for r in rows}, reverse=True)
    for ax, theta in zip(axes, thetas, strict=True):
        mine = [r for r in rows if r["alpha_theta"] == theta and r["divergent"]]
        texts = sorted(t.get_text() for t in ax.texts)
        assert texts == sorted(str(r["diverged_runs"]) for r in mine)
        colours = [matplotlib.colors.to_hex(p.get_facecolor()) for p in ax.patches]
        late = sum(r["first_diverged_episode"] >= 100 for r in mine)
        assert colours.count(matplotlib.colors.to_hex(DIVERGED_COLOURS["after"])) == late > 0
        assert colours.count(matplotlib.colors.to_hex(DIVERGED_COLOURS["warm-up"])) == len(mine) - late
    assert [t.get_text() for t in axes[0].get_yticklabels()][0] == "0.1"
    assert all(t.get_text() == "" for t in axes[1].get_yticklabels())
    plt.close(fig)


def test_run_noise_is_the_sample_standard_error():
    """run_noise from population s.d. equals the standard error of a difference of two means of n runs with the
    sample s.d."""
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=10), rng.normal(size=10)
    expected = np.sqrt(a.var(ddof=1) / 10 + b.var(ddof=1) / 10)
    got = run_noise({"final_reward_std": a.std()}, {"final_reward_std": b.std()}, 10)
    assert got == pytest.approx(expected, rel=1e-12)


def test_every_compare_folder_is_its_stores_recomputed():
    """Every paired.json under docs/results holds what compare computes from the committed sets.csv of the stores it
    names (its pairs with their medians and run-noise counts, Table 1, the learning speeds)."""
    from sb3_i2nac.sweep.compare import learning_speed, load_stores

    found = sorted(RESULTS.glob("**/paired.json"))
    assert len(found) >= 12
    for path in found:
        summary = json.loads(path.read_text())
        rows, shared = load_stores([ROOT / store for store in summary["stores"]])
        groups = by_group(rows)
        runs = int(shared["runs"])
        expected = [
            {"kind": k, "a": a, "b": b, **paired(groups[a], groups[b], runs)} for k, a, b in comparison_pairs(groups)
        ]
        keyed = {(p["a"], p["b"]): p for p in json.loads(json.dumps(expected))}
        assert {(p["a"], p["b"]): p for p in summary["paired"]} == keyed and len(keyed) == len(expected), path
        per_group = {t["group"]: t for t in json.loads(json.dumps(table1(rows, 100)))}  # the stores' order aside
        assert {t["group"]: t for t in summary["table1"]} == per_group, path
        assert summary["learning_speed"] == json.loads(json.dumps(learning_speed(groups))), path


def test_ntd_vs_i2nac_readmes_give_median_noise_and_best_sets_beside_seed_1():
    """The two NTD vs I2NAC folders' READMEs: the median and the run-noise counts beside the mean (paired.json,
    recomputed from the sets.csv files), and at 8000 episodes the best sets as maxima beside their seed-1 values."""
    for episodes in (2000, 8000):
        ntd, i2nac = _by_triple(f"ntd_r10_e{episodes}"), _by_triple(f"i2nac_beta_alpha_r10_e{episodes}")
        median, higher, lower = _recomputed_pair(ntd, i2nac)
        (p,) = _pairs(f"ntd_vs_i2nac_beta_alpha_r10_e{episodes}").values()
        assert p["mean_b_minus_a"] > median  # the mean is carried by the triples NTD loses by much
        text = _flat(RESULTS / f"ntd_vs_i2nac_beta_alpha_r10_e{episodes}" / "README.md")
        if episodes == 2000:
            assert f"| median of the per-triple differences | {_signed(median)} |" in text
            assert f"exceeds 1.96 × its own run noise: I2NAC higher / NTD higher | {higher} / {lower} |" in text
            continue
        assert f"(bootstrap over triples), median {_signed(median)}; the difference exceeds 1.96 × its own run" in text
        assert f"noise in {higher} triples where I2NAC is higher, in {lower} where NTD is" in text
        slow = {a: _by_triple("seed1_theta_slow_r10_e8000", a) for a in ("NTD", "I2NAC")}
        cells = []
        for name, rows in (("NTD", ntd), ("I2NAC", i2nac)):
            alive = [t for t in rows if not rows[t]["divergent"]]
            top = max(alive, key=lambda t, rows=rows: rows[t]["final_reward"])
            cells.append((len(alive), slow[name][top]["final_reward"]))
        assert (
            f"maxima over {cells[0][0]} and {cells[1][0]} surviving sets of 10 noisy runs each; under seed 1 the same "
            f"triples end at {cells[0][1]:.3f} and {cells[1][1]:.3f}" in text
        )
