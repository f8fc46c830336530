"""``i2nac-sweep run``'s own checks: a bad grid file or options refused before anything is computed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import TINY, write_tiny

from sb3_i2nac.sweep.cli import main as cli_main
from sb3_i2nac.sweep.executors import run_grid
from sb3_i2nac.sweep.grid import load_grid
from sb3_i2nac.sweep.store import load_results


def test_cli_rejects_bad_config_before_compute(tmp_path):
    config = yaml.safe_load(yaml.safe_dump(TINY))
    config["algorithms"]["NTD"]["alpha"] = [-0.1]
    path = tmp_path / "bad.yml"
    path.write_text(yaml.safe_dump(config))
    res = subprocess.run(
        [sys.executable, "-m", "sb3_i2nac.sweep.cli", "run", str(path), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2 and "algorithms.NTD.alpha" in res.stderr
    assert not (tmp_path / "o").exists()


def test_cli_threads_option(tmp_path, capsys):
    path = write_tiny(tmp_path)
    out = tmp_path / "cli"
    assert cli_main(["run", str(path), "--out", str(out), "--no-progress", "--threads", "1"]) == 0
    capsys.readouterr()
    run_grid(load_grid(path), tmp_path / "api", progress=False)
    a, b = load_results(tmp_path / "api"), load_results(out)
    for key in ("runs", "rewards", "diverged_episode", "diverged_quantity"):
        np.testing.assert_array_equal(a[key], b[key])
    for flags, message in (
        (["--workers", "2", "--threads", "2"], "--threads is for one local worker"),
        (["--threads", "0"], "--threads must be >= 1"),
    ):
        with pytest.raises(SystemExit) as exit_:
            cli_main(["run", str(path), "--out", str(tmp_path / "o"), *flags])
        assert exit_.value.code == 2 and message in capsys.readouterr().err, flags
    assert not (tmp_path / "o").exists()


def _one_line(err: str) -> str:
    """The one line a CLI failure prints (no traceback)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_cli_failures_are_one_line_naming_the_file_or_key(tmp_path, capsys):
    """Finding 9: garbage or list manifests, folders that are no store or hold no finished shard, a missing
    folder, an --out that cannot be written: one line each, naming it, exit code 2 (no traceback)."""
    path = write_tiny(tmp_path)

    def fails(argv: list[str], *expected: str) -> str:
        capsys.readouterr()
        code = cli_main(argv)
        err = capsys.readouterr().err
        if argv[0] == "run":
            err = "\n".join(line for line in err.splitlines() if not line.startswith("grid tiny:"))
        line = _one_line(err)
        assert code == 2 and all(text in line for text in expected), (argv, line)
        return line

    for name, text, what in (
        ("garbage", "{not json", "manifest.json is not JSON"),
        ("listed", "[1, 2]", "manifest.json holds a JSON list"),
        ("empty", "{}", "manifest.json has no config mapping"),
    ):
        folder = tmp_path / name
        folder.mkdir()
        (folder / "manifest.json").write_text(text)
        fails(["run", str(path), "--out", str(folder), "--no-progress"], f"{folder}: not an i2nac-sweep results", what)
        fails(["report", str(folder)], str(folder), what)
        fails(["status", str(folder)], str(folder), what)
        fails(["export", str(folder), "--set", "0", "--run", "0", "--out", str(tmp_path / "m")], str(folder), what)
        assert sorted(p.name for p in folder.iterdir()) == [".lock", "manifest.json"]  # nothing else written
    bare = tmp_path / "bare"
    bare.mkdir()
    fails(["report", str(bare)], f"{bare}: not an i2nac-sweep results folder (no manifest.json)")
    fails(["report", str(tmp_path / "nowhere")], f"{tmp_path / 'nowhere'}: not an i2nac-sweep results folder (no such")
    fails(["status", str(tmp_path / "nowhere")], "no such folder")
    empty = tmp_path / "empty_store"
    assert cli_main(["run", str(path), "--out", str(empty), "--no-progress", "--shard-size", "100"]) == 0
    (empty / "shards" / "shard_00000.npz").unlink()
    fails(["report", str(empty)], f"{empty} holds no finished shard yet")
    # a store of another grid names the keys that differ
    fails(
        ["run", str(path), "--out", str(empty), "--no-progress", "--episodes", "5"],
        "differing: episodes (3 there, 5 here)",
    )
    # an --out that cannot be written: under a file, or where even root may not write
    (tmp_path / "file").write_text("")
    fails(
        ["run", str(path), "--out", str(tmp_path / "file" / "out"), "--no-progress"], "cannot write the store", "file"
    )
    if Path("/sys").is_dir():
        fails(["run", str(path), "--out", "/sys/i2nac_sweep_test", "--no-progress"], "cannot write the store", "/sys")
    full = tmp_path / "full"
    run_grid(load_grid(path), full, progress=False)
    fails(["report", str(full), "--out", str(tmp_path / "file")], f"{tmp_path / 'file'}: File exists")


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root writes into read-only folders")
def test_cli_read_only_out_is_one_line(tmp_path, capsys):
    path = write_tiny(tmp_path)
    locked = tmp_path / "ro"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        assert cli_main(["run", str(path), "--out", str(locked), "--no-progress"]) == 2
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert "cannot write the store" in err and "Permission denied" in err
    finally:
        locked.chmod(0o755)


def test_export_prints_the_file_it_wrote(tmp_path, capsys):
    """Finding 10: ``export --out e4`` saved e4.zip (SB3 appends the suffix) but printed e4."""
    run_grid(load_grid(write_tiny(tmp_path)), tmp_path / "store", progress=False)
    capsys.readouterr()
    assert cli_main(["export", str(tmp_path / "store"), "--set", "3", "--run", "1", "--out", str(tmp_path / "e4")]) == 0
    printed = json.loads(capsys.readouterr().out)["model"]
    assert printed == str(tmp_path / "e4.zip") and Path(printed).is_file() and not (tmp_path / "e4").exists()
    assert cli_main(["export", str(tmp_path / "store"), "--set", "3", "--run", "1", "--out", str(tmp_path)]) == 2
    assert "is a folder" in _one_line(capsys.readouterr().err)
