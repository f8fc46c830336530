"""tools/render_docs.py: the docs' marked values are their expressions' values over the committed results."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def render_docs():
    spec = importlib.util.spec_from_file_location("render_docs", ROOT / "tools" / "render_docs.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["render_docs"] = module
    spec.loader.exec_module(module)
    return module


def test_every_marked_doc_is_its_render(render_docs):
    """Each tracked Markdown file with markers holds, between them, what its expressions give now: a number
    edited by hand, or a result file changed without rendering, fails here."""
    docs = render_docs.targets()
    assert ROOT / "docs" / "benchmarks.md" in docs
    for doc in docs:
        text = doc.read_text()
        assert render_docs.render(text, doc.name) == text, f"{doc}: run python tools/render_docs.py"


def test_render_replaces_values_and_keeps_the_markers(render_docs):
    text = "a <!--{1 + 2}-->4<!--{}--> b\n<!--{'x' * 3}-->\nold\nlines\n<!--{}-->\nc <!--{len([1])}--><!--{}-->"
    assert render_docs.render(text) == (
        "a <!--{1 + 2}-->3<!--{}--> b\n<!--{'x' * 3}-->\nxxx\n<!--{}-->\nc <!--{len([1])}-->1<!--{}-->"
    )
    assert render_docs.render(render_docs.render(text)) == render_docs.render(text)  # a fixed point


def test_render_reads_the_committed_results(render_docs):
    """The namespace's functions against the files they read: a table cell, a run's last evaluation."""
    import json

    table = json.loads((ROOT / "docs" / "bench" / "mujoco" / "table" / "table.json").read_text())
    hopper = table["Hopper-v5"]["i2nac"]["final_eval"]
    low, high = hopper["ci95"]
    assert render_docs.render("x <!--{stat('table', 'Hopper-v5', 'i2nac')}--><!--{}-->") == (
        f"x <!--{{stat('table', 'Hopper-v5', 'i2nac')}}-->{hopper['mean']:.0f} [{low:.0f}, {high:.0f}]<!--{{}}-->"
    )
    seeds = render_docs.seeds("table", "Hopper-v5", "i2nac")
    run = json.loads((ROOT / "docs" / "bench" / "mujoco" / "table" / "Hopper-v5" / "i2nac" / "seed_0.json").read_text())
    files = sorted((ROOT / "docs" / "bench" / "mujoco" / "table" / "Hopper-v5" / "i2nac").glob("seed_*.json"))
    assert seeds == sorted(int(f.stem[5:]) for f in files) and seeds[:3] == [0, 1, 2]
    assert render_docs.final("table", "Hopper-v5", "i2nac", 0) == run["evaluations"][-1]["mean"]


def test_paired_differences_are_seed_by_seed(render_docs):
    """paired_finals(): the mean of per-seed differences over the seeds both rows hold, with its t interval, recomputed
    here from the run files (the mean action's seeds 0-6 against the table's expected action)."""
    import json
    import math
    import statistics

    mujoco = ROOT / "docs" / "bench" / "mujoco"
    a = mujoco / "table" / "Hopper-v5" / "i2nac"
    b = mujoco / "2026-12-21_hopper_mean_action" / "Hopper-v5" / "i2nac"
    common = sorted({p.name for p in a.glob("seed_*.json")} & {p.name for p in b.glob("seed_*.json")})
    diffs = [json.loads((a / n).read_text())["evaluations"][-1]["mean"]
             - json.loads((b / n).read_text())["evaluations"][-1]["mean"] for n in common]  # fmt: skip
    mean = statistics.fmean(diffs)
    half = render_docs._bench().T975[len(diffs) - 1] * statistics.stdev(diffs) / math.sqrt(len(diffs))
    text = render_docs.paired_finals("Hopper-v5", ("table", "i2nac"), ("2026-12-21_hopper_mean_action", "i2nac"))
    assert text == f"{mean:.0f} [{mean - half:.0f}, {mean + half:.0f}] over {len(diffs)} seeds"
    with pytest.raises(ValueError, match="share no seed"):
        render_docs.paired_finals("Hopper-v5", ("table", "i2nac"), ("2026-12-24_hopper_entropy", "ent0.003"))


def test_a_failing_expression_and_an_unclosed_marker_are_named(render_docs):
    with pytest.raises(render_docs.RenderError, match=r"page.md:2: <!--\{stat\('nope', 'x', 'y'\)\}-->: FileNotFound"):
        render_docs.render("line one\nis <!--{stat('nope', 'x', 'y')}-->1<!--{}-->", "page.md")
    with pytest.raises(render_docs.RenderError, match="page.md:2: a marked value starts the line"):
        render_docs.render("text\n<!--{1}-->1<!--{}--> and more", "page.md")
    with pytest.raises(render_docs.RenderError, match="2 opening markers .* but 1 closing"):
        render_docs.render("a <!--{1}-->1<!--{}--> and <!--{2}-->2", "page.md")


def test_check_exits_1_naming_a_stale_doc(render_docs, monkeypatch, tmp_path, capsys):
    doc = tmp_path / "page.md"
    doc.write_text("x <!--{2 * 2}-->5<!--{}-->\n")
    monkeypatch.setattr(render_docs, "targets", lambda: [doc])
    monkeypatch.setattr(render_docs, "ROOT", tmp_path)
    assert render_docs.main(["--check"]) == 1
    assert "page.md: a marked value differs from its render" in capsys.readouterr().err
    assert doc.read_text() == "x <!--{2 * 2}-->5<!--{}-->\n"  # --check writes nothing
    assert render_docs.main([]) == 0 and doc.read_text() == "x <!--{2 * 2}-->4<!--{}-->\n"
    assert render_docs.main(["--check"]) == 0
