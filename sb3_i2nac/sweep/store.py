"""The results store: a folder with one file per finished shard, resumable, continuable, exportable.

The store is a folder::

    DIR/manifest.json            the grid's config and fingerprint (a rerun must match it)
    DIR/shards/shard_00000.npz   one file per finished shard, written atomically (temp file + rename)
    DIR/partial/shard_00000.npz  the checkpoint of a shard in flight (:class:`Checkpoint`), gone once it is stored

A shard file holds, for its runs (global run indices ``runs``): ``rewards`` (runs x episodes, average
reward per step, nan after a divergence), ``diverged_episode`` (-1: never), ``diverged_quantity`` (index
into :data:`~sb3_i2nac.sweep.engine.QUANTITIES`, -1: never), the final ``theta``, ``w`` and ``v`` of
every run that did not diverge (``final_theta`` ..., nan rows otherwise; :func:`export_run`), and ``code``,
the code and device that computed it (:func:`~sb3_i2nac.sweep.shard.computed_by`). A killed run loses at
most the shards in flight; rerun with the same arguments, it recomputes only the missing shards, and since
every run's random stream depends on the grid file alone, the results are bit-for-bit those of an
uninterrupted run.

A shard in flight is not lost either (local executor): every ``checkpoint_seconds`` its population's whole
state and its rewards so far are written atomically to ``DIR/partial/shard_00000.npz``
(:func:`~sb3_i2nac.sweep.shard.run_shard`); a rerun continues the shard from there, bit for bit as if it had
not stopped, and removes the file once the shard is stored. A checkpoint written by other code (see
:func:`~sb3_i2nac.sweep.shard.code_fingerprint`) or of another grid is not resumed: the shard starts over,
with a warning that says why. Every reader of a checkpoint reads it through :class:`Checkpoint`.

A finished store is not lost when its runs turn out too short: :func:`continue_store` starts a store of the
same grid at more episodes from it (``i2nac-sweep run ... --episodes 4000 --continue-from OLD``): each of
OLD's shards becomes the checkpoint its shard continues from, so only the new episodes are computed, and the
result is bit for bit that of a run of the longer grid from the start. The manifest records the source
(``continued_from``).

Who writes the store: :func:`~sb3_i2nac.sweep.executors.run_grid`; who reads it: :func:`load_results`
(``i2nac-sweep report``), :func:`store_status` (``status``), :func:`export_run` (``export``).
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from sb3_i2nac.sweep.engine import Population, divergence_record_of
from sb3_i2nac.sweep.grid import Grid, parse_grid
from sb3_i2nac.sweep.shard import (
    FINAL_KEYS,
    SHARD_KEYS,
    checkpoint_identity,
    code_fingerprint,
    computed_by,
    population_for,
)

__all__ = [
    "Checkpoint",
    "StoreMismatchError",
    "checkpoint_episodes",
    "continue_store",
    "export_run",
    "load_results",
    "missing_shards",
    "open_store",
    "partial_path",
    "shard_path",
    "shards_to_run",
    "store_shard",
    "store_status",
    "write_atomic",
]


class StoreMismatchError(ValueError):
    """The output folder holds results of a different grid."""


def shard_path(out: Path, shard: int) -> Path:
    return Path(out) / "shards" / f"shard_{shard:05d}.npz"


def partial_path(out: Path, shard: int) -> Path:
    """Where the checkpoint of an unfinished shard lives."""
    return Path(out) / "partial" / f"shard_{shard:05d}.npz"


def write_atomic(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write an ``.npz`` so that the file either does not exist or is complete."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


@dataclasses.dataclass
class Checkpoint:
    """A shard in flight, as its file ``DIR/partial/shard_00000.npz`` holds it: the file's one reader and writer.

    In the file: ``identity/<key>`` (strings: :func:`~sb3_i2nac.sweep.shard.checkpoint_identity`, what the
    shard must be to resume it), ``population/<key>`` (:meth:`~sb3_i2nac.sweep.engine.Population.state_dict`)
    and ``rewards`` (runs x the episodes done).
    """

    identity: dict[str, str]
    state: dict[str, np.ndarray]
    rewards: np.ndarray

    #: what reading a checkpoint that is missing, truncated or not ours raises
    UNREADABLE: ClassVar[tuple[type[BaseException], ...]] = (OSError, ValueError, KeyError, zipfile.BadZipFile)

    @classmethod
    def of(cls, population: Population, rewards: np.ndarray, identity: dict[str, str]) -> Checkpoint:
        """The checkpoint of ``population`` now (``rewards``: all episodes' array; the episodes done are kept)."""
        return cls(dict(identity), population.state_dict(), rewards[:, : population.episode])

    @property
    def episode(self) -> int:
        """Episodes done."""
        return int(self.state["episode"])

    def divergence_record(self) -> tuple[np.ndarray, np.ndarray]:
        """``(diverged_episode, diverged_quantity)`` so far of all the shard's learners (-1: not diverged)."""
        return divergence_record_of(self.state)

    def write(self, path: Path) -> None:
        """Write the file atomically (:func:`write_atomic`)."""
        arrays = {f"population/{key}": value for key, value in self.state.items()}
        arrays.update({f"identity/{key}": np.array(value) for key, value in self.identity.items()})
        arrays["rewards"] = self.rewards
        write_atomic(Path(path), arrays)

    @staticmethod
    def episodes_in(path: Path) -> int:
        """Episodes done in the file's checkpoint, reading that one entry only (an npz member loads on access);
        raises one of :attr:`UNREADABLE` as :meth:`read` does."""
        with np.load(path) as data:
            return int(data["population/episode"])

    @classmethod
    def read(cls, path: Path) -> Checkpoint:
        """Read the file; raises one of :attr:`UNREADABLE` when it is missing, truncated or not a checkpoint."""
        with np.load(path) as data:
            identity = {key.split("/", 1)[1]: str(data[key]) for key in data.files if key.startswith("identity/")}
            state = {key.split("/", 1)[1]: data[key] for key in data.files if key.startswith("population/")}
            return cls(identity, state, data["rewards"])


def checkpoint_episodes(out: Path, shard: int) -> int:
    """Episodes done in the shard's checkpoint (0 if there is none or it cannot be read): for progress bars."""
    try:
        return Checkpoint.episodes_in(partial_path(out, shard))
    except Checkpoint.UNREADABLE:
        return 0


def open_store(grid: Grid, out: Path, continued_from: dict[str, Any] | None = None) -> None:
    """Create the store, or check that an existing one belongs to the same grid (``continued_from``: the store
    it was continued from, recorded in a new manifest; see :func:`continue_store`).

    Temp files left by a run killed while writing a shard or a checkpoint are removed, and so are the
    checkpoints of shards already stored (killed between the two writes); one driver per store at a time.
    """
    out = Path(out)
    manifest = out / "manifest.json"
    for stale in [*(out / "shards").glob("*.tmp"), *(out / "partial").glob("*.tmp")]:
        stale.unlink(missing_ok=True)
    for done in (out / "partial").glob("shard_*.npz"):
        if (out / "shards" / done.name).exists():
            done.unlink(missing_ok=True)
    record = {"fingerprint": grid.fingerprint(), "num_shards": grid.num_shards, "config": grid.config}
    if continued_from is not None:
        record["continued_from"] = continued_from
    if manifest.exists():
        old = json.loads(manifest.read_text())
        if old.get("fingerprint") != record["fingerprint"]:
            raise StoreMismatchError(
                f"{out} holds results of a different grid (fingerprint {old.get('fingerprint')}, this grid "
                f"{record['fingerprint']}); use another --out folder"
            )
        return
    out.mkdir(parents=True, exist_ok=True)
    tmp = manifest.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, indent=2) + "\n")  # keep the file order: it orders the runs
    os.replace(tmp, manifest)


def continue_store(grid: Grid, out: str | Path, source: str | Path) -> list[int]:
    """Open the store ``out`` of ``grid`` and seed it from the finished store ``source`` of the same grid at
    fewer episodes: every shard of ``source`` that ``out`` has neither stored nor checkpointed becomes the
    checkpoint (``out/partial/``) from which :func:`~sb3_i2nac.sweep.executors.run_grid`'s local executor
    continues it. Returns the shards seeded. Raises :class:`StoreMismatchError` when ``source`` holds another
    grid (anything but the episode count differs), ``ValueError`` when it is not shorter or a shard lacks the
    final states."""
    out, source = Path(out), Path(source)
    try:
        manifest = json.loads((source / "manifest.json").read_text())
        shorter = manifest["config"]
    except (OSError, ValueError, KeyError) as err:
        raise FileNotFoundError(f"{source}: not an i2nac-sweep results folder (manifest.json: {err})") from None
    if {**shorter, "episodes": grid.episodes} != grid.config:
        differ = sorted(
            k for k in set(shorter) | set(grid.config) if k != "episodes" and shorter.get(k) != grid.config.get(k)
        )
        raise StoreMismatchError(f"{source} holds another grid than this one (besides episodes, {differ} differ)")
    done = int(shorter["episodes"])
    if done >= grid.episodes:
        raise ValueError(
            f"{source} has {done} episodes per run; continuing needs more (got --episodes {grid.episodes})"
        )
    origin = {"store": str(source), "episodes": done, "fingerprint": manifest.get("fingerprint")}
    open_store(grid, out, continued_from=origin)
    seeded = []
    for shard in missing_shards(grid, out):
        if partial_path(out, shard).exists() or not shard_path(source, shard).exists():
            continue
        with np.load(shard_path(source, shard)) as data:
            arrays = {key: data[key] for key in data.files}
        runs = grid.shard_runs(shard)
        missing = [key for key in SHARD_KEYS if key not in arrays]
        if missing or not np.array_equal(arrays["runs"], runs):
            raise ValueError(f"{shard_path(source, shard)}: cannot be continued (lacks {missing} or other runs)")
        population = population_for(grid, runs)
        population.continue_from(
            done, arrays["diverged_episode"], arrays["diverged_quantity"],
            arrays["final_theta"], arrays["final_w"], arrays["final_v"],
        )  # fmt: skip
        rewards = np.full((len(runs), grid.episodes), np.nan)
        rewards[:, :done] = arrays["rewards"]
        identity = checkpoint_identity(grid, shard, population.device)
        Checkpoint.of(population, rewards, identity).write(partial_path(out, shard))
        seeded.append(shard)
    return seeded


def missing_shards(grid: Grid, out: Path) -> list[int]:
    return [i for i in range(grid.num_shards) if not shard_path(out, i).exists()]


def shards_to_run(grid: Grid, out: Path, shards: Iterable[int] | None = None) -> list[int]:
    """The shards still missing from the store: all of the grid's, or those of ``shards`` (each once, in order).

    Raises ``ValueError`` for an index outside the grid (it would write a shard file with no runs).
    """
    if shards is None:
        return missing_shards(grid, out)
    shards = list(dict.fromkeys(int(i) for i in shards))
    outside = [i for i in shards if not 0 <= i < grid.num_shards]
    if outside:
        raise ValueError(f"shards {outside} are not in the grid (shards 0..{grid.num_shards - 1})")
    return [i for i in shards if not shard_path(out, i).exists()]


def store_shard(out: Path, shard: int, arrays: dict[str, np.ndarray], device: str) -> None:
    """Write a finished shard into the store, stamped (key ``code``) with :func:`computed_by` (so a store
    resumed by other code or on another device says so in its report), then drop its checkpoint."""
    write_atomic(shard_path(out, shard), {**arrays, "code": np.array(computed_by(device))})
    partial_path(out, shard).unlink(missing_ok=True)


def _refuse_report_of_parts(out: Path, manifest: dict[str, Any]) -> None:
    """A folder that ``i2nac-sweep report`` wrote over several stores has a manifest but no shards."""
    if "parts" in manifest:
        stores = ", ".join(part["store"] for part in manifest["parts"])
        raise FileNotFoundError(f"{out} is a report over the stores {stores}, not a store; read those")


def store_status(out: str | Path) -> dict[str, Any]:
    """Where a results folder stands, computing nothing: its grid, the finished shards and, for every shard in
    flight, its checkpoint's episode, learners, how many of them diverged so far, and whether this checkout's
    code would continue it (a checkpoint is continued only by the code that wrote it)."""
    out = Path(out)
    try:
        manifest = json.loads((out / "manifest.json").read_text())
        grid = parse_grid(manifest["config"])
    except (OSError, ValueError, KeyError) as err:
        raise FileNotFoundError(f"{out}: not an i2nac-sweep results folder (manifest.json: {err})") from None
    _refuse_report_of_parts(out, manifest)
    unfinished = missing_shards(grid, out)
    this_code = {computed_by("cpu")}  # a checkpoint's "code" identity
    in_flight = []
    for shard in unfinished:
        path = partial_path(out, shard)
        if not path.exists():
            continue
        try:
            checkpoint = Checkpoint.read(path)
            episode, (diverged, _) = checkpoint.episode, checkpoint.divergence_record()
            code = checkpoint.identity["code"]
        except Checkpoint.UNREADABLE as err:
            in_flight.append({"shard": shard, "unreadable": str(err)})
            continue
        in_flight.append(
            {
                "shard": shard,
                "episode": episode,
                "learners": int(diverged.size),
                "diverged": int((diverged >= 0).sum()),
                "code": code,
                "resumable_here": code in this_code,
            }
        )
    return {
        "grid": grid.config.get("name"),
        "fingerprint": grid.fingerprint(),
        "runs_total": grid.num_runs,
        "episodes": grid.episodes,
        "num_shards": grid.num_shards,
        "finished_shards": grid.num_shards - len(unfinished),
        "in_flight": in_flight,
        "this_code": code_fingerprint(),
    }


def load_results(out: str | Path, grid: Grid | None = None) -> dict[str, Any]:
    """All finished shards of a store, concatenated in run order, with the manifest's config."""
    out = Path(out)
    manifest = json.loads((out / "manifest.json").read_text())
    _refuse_report_of_parts(out, manifest)
    parts: dict[str, list[np.ndarray]] = {key: [] for key in SHARD_KEYS}
    computed: dict[str, int] = {}
    for i in range(manifest["num_shards"]):
        path = shard_path(out, i)
        if not path.exists():
            continue
        with np.load(path) as data:
            for key in SHARD_KEYS:
                if key in data.files:
                    parts[key].append(data[key])
                elif key in FINAL_KEYS:  # a shard stored before final states were: nothing to export
                    parts[key].append(np.full((len(data["runs"]), 0), np.nan))
            code = str(data["code"]) if "code" in data.files else "unrecorded"  # shards stored before the stamp
        computed[code] = computed.get(code, 0) + 1
    if not parts["runs"]:
        raise FileNotFoundError(f"{out} holds no finished shard yet")
    for key in FINAL_KEYS:  # shards with and without final states: the old ones get nan rows
        width = max(part.shape[1] for part in parts[key])
        parts[key] = [np.pad(p, ((0, 0), (0, width - p.shape[1])), constant_values=np.nan) for p in parts[key]]
    arrays = {key: np.concatenate(value) for key, value in parts.items()}
    arrays["config"] = manifest["config"]
    arrays["num_shards"] = manifest["num_shards"]
    arrays["finished_shards"] = len(parts["runs"])
    arrays["computed_by"] = computed  # computed_by(device) -> number of shards
    arrays["continued_from"] = manifest.get("continued_from")  # the shorter store it continues, or None
    return arrays


def export_run(out: str | Path, set_index: int, run: int, path: str | Path | None = None, **kwargs: Any) -> Any:
    """Run ``run`` (0..runs-1) of set ``set_index`` (``sets.csv``'s ``set``) of a store as an SB3 model.

    The model (:meth:`~sb3_i2nac.sweep.engine.Population.to_model`) holds the run's final ``theta``, ``w`` and
    ``v``, its step sizes, critic and random stream, and an episode count of the grid's episodes; it is saved
    to ``path`` if given. A diverged run, or a store whose shards predate stored final states, raises
    ``ValueError``; ``kwargs`` go to the model.
    """
    out = Path(out)
    manifest = json.loads((out / "manifest.json").read_text())
    grid = parse_grid(manifest["config"])
    if not 0 <= set_index < len(grid.sets):
        raise ValueError(f"set must be in 0..{len(grid.sets) - 1}, got {set_index}")
    if not 0 <= run < grid.runs:
        raise ValueError(f"run must be in 0..{grid.runs - 1}, got {run}")
    index = set_index * grid.runs + run
    shard = index // grid.shard_size
    if not shard_path(out, shard).exists():
        raise ValueError(f"shard {shard} (set {set_index}, run {run}) is not finished in {out}")
    with np.load(shard_path(out, shard)) as data:
        row = int(np.flatnonzero(data["runs"] == index)[0])
        if any(key not in data.files for key in FINAL_KEYS):
            raise ValueError(f"{shard_path(out, shard)} was stored before runs' final states were: rerun it to export")
        if int(data["diverged_episode"][row]) >= 0:
            raise ValueError(f"set {set_index}, run {run} diverged in episode {int(data['diverged_episode'][row])}")
        final = {key: data[key][row] for key in FINAL_KEYS}
    population = population_for(grid, np.array([index]))
    population.theta[0], population.w[0], population.v[0] = final["final_theta"], final["final_w"], final["final_v"]
    population.episode = grid.episodes
    model = population.to_model(0, **kwargs)
    if path is not None:
        model.save(path)
    return model
