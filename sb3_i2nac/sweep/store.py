"""The results store: a folder with one file per finished shard, resumable, continuable, exportable.

The store is a folder::

    DIR/manifest.json            the grid's config and fingerprint (a rerun must match it)
    DIR/.lock                    the writer's lock (:func:`lock_store`): one run at a time per store
    DIR/shards/shard_00000.npz   one file per finished shard, written atomically (temp file + rename)
    DIR/partial/shard_00000.npz  the checkpoint of a shard in flight (:class:`Checkpoint`), gone once it is stored

A shard file says what it is: ``grid_fingerprint`` (its grid's :meth:`~sb3_i2nac.sweep.grid.Grid.fingerprint`),
``shard`` (its index), ``runs`` (its global run indices) and ``run_keys`` (their random-stream keys); and holds,
for its runs, ``rewards`` (runs x episodes, average reward per step, nan after a divergence),
``diverged_episode`` (-1: never), ``diverged_quantity`` (index into :data:`~sb3_i2nac.sweep.records.QUANTITIES`,
-1: never), the final ``theta``, ``w`` and ``v`` of every run that did not diverge (``final_theta`` ..., nan
rows otherwise; :func:`export_run`), and ``code``, the code and device that computed it
(:func:`~sb3_i2nac.sweep.shard.computed_by`). A killed run loses at most the shards in flight; rerun with the
same arguments, it recomputes only the missing shards, and since every run's random stream depends on the grid
file alone, the results are bit-for-bit those of an uninterrupted run.

Every reader checks a shard file against the grid of the manifest before it uses it (:func:`read_shard`,
:func:`check_shard_file`: every entry's CRC, its grid, index, runs, keys and shapes): a file that is
unreadable (truncated, corrupt) or is not that shard of that grid (copied from another store or slot) is
*unusable* — named by ``report``, ``status`` and ``export``, counted as missing, and recomputed (replaced) by
the next ``run``. Files stored before shard files carried their grid and index are checked by their runs and
shapes. A folder without ``manifest.json`` becomes a grid's store only if none of its shard files or
checkpoints is of another grid (:func:`open_store`).

One writer at a time: a run holds the store's lock (``fcntl.flock`` on ``DIR/.lock``, released when the run
ends, however it ends) from before it reads anything until it stops; a second run into the store is refused
(:class:`StoreInUseError`) before it touches anything. Readers (``report``, ``status``, ``export``) take no lock.

A shard in flight is not lost either (local executor): every ``checkpoint_seconds`` its population's whole
state and its rewards so far are written atomically to ``DIR/partial/shard_00000.npz``
(:func:`~sb3_i2nac.sweep.shard.run_shard`); a rerun continues the shard from there, bit for bit as if it had
not stopped, and removes the file once the shard is stored. A checkpoint written by other code (see
:func:`~sb3_i2nac.sweep.shard.code_fingerprint`) or of another grid is not resumed: the shard starts over,
with a warning that says why. Every reader of a checkpoint reads it through
:class:`~sb3_i2nac.sweep.checkpoint.Checkpoint`.

A finished store is not lost when its runs turn out too short: :func:`continue_store` starts a store of the
same grid at more episodes from it (``i2nac-sweep run ... --episodes 4000 --continue-from OLD``): each of
OLD's shards becomes the checkpoint its shard continues from, so only the new episodes are computed, and the
result is bit for bit that of a run of the longer grid from the start. The manifest records the source
(``continued_from``).

Who writes the store: :func:`~sb3_i2nac.sweep.executors.run_grid`; who reads it: :func:`load_results`
(``i2nac-sweep report``), :func:`store_status` (``status``), :func:`export_run` (``export``).
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import time
import warnings
import zipfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: stores are not locked
    fcntl = None  # type: ignore[assignment]

from sb3_i2nac.convert import to_model
from sb3_i2nac.sweep.checkpoint import FILE_MODE, UNREADABLE, Checkpoint, write_atomic, write_text_atomic
from sb3_i2nac.sweep.grid import Grid, GridError, parse_grid
from sb3_i2nac.sweep.shard import (
    FINAL_KEYS,
    RUN_ARRAYS,
    SHARD_KEYS,
    checkpoint_identity,
    code_fingerprint,
    computed_by,
    population_for,
)

__all__ = [
    "LOCK_FILE",
    "Checkpoint",
    "NotAStoreError",
    "StoreInUseError",
    "StoreMismatchError",
    "UnusableShardError",
    "check_shard_file",
    "check_shard_indices",
    "checkpoint_episodes",
    "config_differences",
    "continue_store",
    "export_run",
    "load_results",
    "lock_store",
    "manifest_grid",
    "missing_shards",
    "model_file",
    "open_store",
    "partial_path",
    "plan_shards",
    "read_manifest",
    "read_shard",
    "result_problem",
    "shard_path",
    "shards_to_run",
    "start_shards",
    "store_shard",
    "store_status",
    "stored_shards",
    "write_atomic",
]

#: the store's lock file (``DIR/.lock``; :func:`lock_store`)
LOCK_FILE = ".lock"
#: the small entries of a shard file read to tell what it is (:func:`check_shard_file`)
_IDENTITY_ENTRIES = ("grid_fingerprint", "shard", "runs", "run_keys")


class StoreMismatchError(ValueError):
    """The output folder holds results of a different grid, or something that is not a store's."""


class NotAStoreError(FileNotFoundError):
    """A folder read as a store is none: no such folder, no ``manifest.json``, or one that is not a store's."""


class StoreInUseError(RuntimeError):
    """Another process holds the store's lock: it is running a grid into the store (:func:`lock_store`)."""


class UnusableShardError(ValueError):
    """A shard file that cannot be read, or is not the shard of this grid whose place it takes; counted as
    missing (the next run recomputes it)."""

    def __init__(self, path: Path, reason: str) -> None:
        self.path, self.reason = Path(path), reason
        super().__init__(f"{path}: {reason}")


def shard_path(out: Path, shard: int) -> Path:
    return Path(out) / "shards" / f"shard_{shard:05d}.npz"


def partial_path(out: Path, shard: int) -> Path:
    """Where the checkpoint of an unfinished shard lives."""
    return Path(out) / "partial" / f"shard_{shard:05d}.npz"


# --- the lock --------------------------------------------------------------------------------------------------

#: the stores whose lock this process holds: resolved folder -> [lock file descriptor, depth]
_HELD: dict[str, list[int]] = {}


@contextlib.contextmanager
def lock_store(out: str | Path) -> Iterator[None]:
    """Hold the store's lock (an OS file lock, ``fcntl.flock`` on ``DIR/.lock``) while the block runs: one
    writer per store. The OS releases it when the process ends, killed included. Re-entrant in one process.

    Raises :class:`StoreInUseError` at once, before anything of the store is read or written, when another
    process holds it (the folder is created if missing); ``OSError`` when the folder cannot be written.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    key = str(out.resolve())
    if key in _HELD:
        _HELD[key][1] += 1
        try:
            yield
        finally:
            _HELD[key][1] -= 1
        return
    fd = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT, FILE_MODE)
    try:
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
                raise StoreInUseError(
                    f"{out} is in use by another i2nac-sweep run ({holder}; lock {out / LOCK_FILE}): wait for it to "
                    "end, or use another --out folder"
                ) from None
        os.ftruncate(fd, 0)
        stamp = time.strftime("%Y-%m-%d %H:%M:%S")
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()} since {stamp}\n".encode(), 0)
        _HELD[key] = [fd, 1]
        try:
            yield
        finally:
            del _HELD[key]
    finally:
        os.close(fd)  # releases the lock


# --- the manifest ----------------------------------------------------------------------------------------------


def read_manifest(out: str | Path) -> dict[str, Any]:
    """The store's ``manifest.json``; :class:`NotAStoreError` (one line, naming the folder) when there is no
    folder, no manifest, or one that is not a store's (not JSON, not a mapping holding ``config``)."""
    out = Path(out)
    if not out.is_dir():
        raise NotAStoreError(f"{out}: not an i2nac-sweep results folder (no such folder)")
    try:
        text = (out / "manifest.json").read_text()
    except FileNotFoundError:
        raise NotAStoreError(f"{out}: not an i2nac-sweep results folder (no manifest.json)") from None
    except (OSError, UnicodeDecodeError) as err:
        raise NotAStoreError(f"{out}: not an i2nac-sweep results folder (manifest.json: {_os_reason(err)})") from None
    try:
        manifest = json.loads(text)
    except ValueError as err:
        raise NotAStoreError(f"{out}: not an i2nac-sweep results folder (manifest.json is not JSON: {err})") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("config"), dict):
        what = "has no config mapping" if isinstance(manifest, dict) else f"holds a JSON {type(manifest).__name__}"
        raise NotAStoreError(f"{out}: not an i2nac-sweep results folder (manifest.json {what})")
    return manifest


def manifest_grid(out: str | Path, manifest: dict[str, Any]) -> Grid:
    """The grid of a store's manifest (:func:`read_manifest`); :class:`NotAStoreError` if it is not a valid grid."""
    try:
        return parse_grid(manifest["config"])
    except GridError as err:
        raise NotAStoreError(f"{out}: manifest.json's config is not a valid grid ({err})") from None


def _os_reason(err: BaseException) -> str:
    return err.strerror if isinstance(err, OSError) and err.strerror else str(err)


def config_differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """The dotted keys in which two grid configs differ (``["episodes", "algorithms.NTD.alpha"]``)."""
    if not (isinstance(a, dict) and isinstance(b, dict)):
        return [] if a == b else [prefix or "config"]
    out = []
    for key in [*a, *(k for k in b if k not in a)]:
        where = f"{prefix}.{key}" if prefix else str(key)
        if key not in a or key not in b:
            out.append(where)
        else:
            out += config_differences(a[key], b[key], where)
    if not out and list(a) != list(b):
        out.append(f"{prefix or 'config'} (key order)")  # the file's order orders the runs
    return out


def _differences_text(old: dict[str, Any], new: dict[str, Any]) -> str:
    differ = config_differences(old, new)
    shown = []
    for key in differ[:6]:
        if key.endswith(" (key order)"):
            shown.append(key)
            continue
        a, b = _lookup(old, key), _lookup(new, key)
        scalar = not isinstance(a, dict | list) and not isinstance(b, dict | list)
        shown.append(f"{key} ({a!r} there, {b!r} here)" if scalar else key)
    more = f" and {len(differ) - 6} more" if len(differ) > 6 else ""
    return ", ".join(shown) + more


def _lookup(config: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        if not isinstance(config, dict) or part not in config:
            return None
        config = config[part]
    return config


# --- shard files -----------------------------------------------------------------------------------------------


def result_problem(
    grid: Grid, shard: int, arrays: dict[str, Any], shapes: dict[str, tuple] | None = None
) -> str | None:
    """Why ``arrays`` (a shard file's entries, or a result of :func:`~sb3_i2nac.sweep.shard.run_shard`) are not
    shard ``shard`` of ``grid``, or ``None``. ``shapes``: every entry's shape, where ``arrays`` holds only the
    identity entries. A file stored before shard files carried their grid and index (no ``grid_fingerprint``,
    ``shard``, ``run_keys``) is checked by its runs and shapes only."""
    shapes = {key: np.shape(value) for key, value in arrays.items()} if shapes is None else shapes
    lacking = [key for key in ("runs", "rewards", "diverged_episode", "diverged_quantity") if key not in shapes]
    if lacking:
        return f"not a shard file (it lacks {', '.join(lacking)})"
    if "grid_fingerprint" in arrays and str(arrays["grid_fingerprint"]) != grid.fingerprint():
        return (
            f"holds results of another grid (fingerprint {arrays['grid_fingerprint']}, this store's grid "
            f"{grid.fingerprint()})"
        )
    if "shard" in arrays and int(arrays["shard"]) != shard:
        return f"holds shard {int(arrays['shard'])}'s results, not shard {shard}'s"
    runs = grid.shard_runs(shard)
    got = np.asarray(arrays["runs"]).reshape(-1)
    if got.shape != runs.shape or not np.array_equal(got, runs):
        held = f"runs {got.min()}..{got.max()}" if got.size else "no runs"
        return f"holds {held}, not this shard's runs {runs[0]}..{runs[-1]}"
    if "run_keys" in arrays and not np.array_equal(arrays["run_keys"], grid.run_keys(runs)):
        return "its runs' random-stream keys are not this grid's (another seed or other step sizes)"
    n = len(runs)
    expected: dict[str, tuple] = {
        "rewards": (n, grid.episodes),
        "diverged_episode": (n,),
        "diverged_quantity": (n,),
        "run_keys": (n,),
    }
    for key, shape in expected.items():
        if key in shapes and tuple(shapes[key]) != shape:
            return f"its {key} has shape {tuple(shapes[key])}, expected {shape}"
    for key in FINAL_KEYS:  # (runs, parameters)
        if key in shapes and (len(shapes[key]) != 2 or shapes[key][0] != n):
            return f"its {key} has shape {tuple(shapes[key])}, expected ({n}, parameters)"
    return None


def _unreadable(path: Path, err: BaseException) -> UnusableShardError:
    return UnusableShardError(path, f"unreadable ({type(err).__name__}: {_os_reason(err)})")


def read_shard(grid: Grid, out: str | Path, shard: int) -> dict[str, np.ndarray]:
    """Every entry of the store's shard file, checked to be shard ``shard`` of ``grid`` (every entry is read,
    so a corrupt one fails its CRC); :class:`UnusableShardError` saying why not."""
    path = shard_path(out, shard)
    try:
        with np.load(path) as data:
            arrays = {key: data[key] for key in data.files}
    except UNREADABLE as err:
        raise _unreadable(path, err) from None
    problem = result_problem(grid, shard, arrays)
    if problem is not None:
        raise UnusableShardError(path, problem)
    return arrays


def check_shard_file(grid: Grid, out: str | Path, shard: int) -> None:
    """As :func:`read_shard`, keeping nothing in memory: every entry's CRC, its shapes (from the headers) and
    the identity entries; :class:`UnusableShardError` saying why the file is not shard ``shard`` of ``grid``."""
    path = shard_path(out, shard)
    try:
        with zipfile.ZipFile(path) as archive:
            broken = archive.testzip()  # reads every entry
            if broken is not None:
                raise zipfile.BadZipFile(f"{broken} fails its CRC check")
            shapes = {}
            for info in archive.infolist():
                with archive.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    header = (
                        np.lib.format.read_array_header_1_0
                        if version == (1, 0)
                        else np.lib.format.read_array_header_2_0
                    )
                    shapes[info.filename.removesuffix(".npy")] = header(fh)[0]
        with np.load(path) as data:
            arrays = {key: data[key] for key in _IDENTITY_ENTRIES if key in data.files}
    except UNREADABLE as err:
        raise _unreadable(path, err) from None
    problem = result_problem(grid, shard, arrays, shapes)
    if problem is not None:
        raise UnusableShardError(path, problem)


def stored_shards(grid: Grid, out: str | Path) -> tuple[list[int], dict[int, str]]:
    """``(finished, unusable)``: the shards whose files are this grid's and sound (:func:`check_shard_file`),
    and the files there that are not, with why (counted as missing)."""
    finished, unusable = [], {}
    for shard in range(grid.num_shards):
        if not shard_path(out, shard).exists():
            continue
        try:
            check_shard_file(grid, out, shard)
        except UnusableShardError as err:
            unusable[shard] = err.reason
            continue
        finished.append(shard)
    return finished, unusable


def missing_shards(grid: Grid, out: Path) -> list[int]:
    """The shards without a sound file of this grid (none, or an unusable one: :func:`stored_shards`)."""
    finished = set(stored_shards(grid, out)[0])
    return [i for i in range(grid.num_shards) if i not in finished]


def check_shard_indices(grid: Grid, shards: Iterable[int] | None) -> list[int] | None:
    """The shards asked for, each once, in order (``None``: all); ``ValueError`` for one outside the grid (it
    would write a shard file with no runs). Reads nothing."""
    if shards is None:
        return None
    shards = list(dict.fromkeys(int(i) for i in shards))
    outside = [i for i in shards if not 0 <= i < grid.num_shards]
    if outside:
        raise ValueError(f"shards {outside} are not in the grid (shards 0..{grid.num_shards - 1})")
    return shards


def plan_shards(grid: Grid, out: Path, shards: Iterable[int] | None = None) -> tuple[list[int], dict[int, str]]:
    """``(todo, unusable)``: the shards still to compute (all of the grid's, or of ``shards``, lacking a sound
    file) and, of those, the ones whose file is there but unusable, with why (:func:`stored_shards`)."""
    chosen = check_shard_indices(grid, shards)
    finished, unusable = stored_shards(grid, out)
    done = set(finished)
    todo = [i for i in (range(grid.num_shards) if chosen is None else chosen) if i not in done]
    return todo, {i: unusable[i] for i in todo if i in unusable}


def start_shards(grid: Grid, out: Path, shards: list[int] | None) -> list[int]:
    """The shards of ``shards`` (None: all) that the store lacks a sound file of, warning about each whose file
    is there but unusable (:func:`plan_shards`): it is recomputed. The caller holds the
    store's lock."""
    todo, unusable = plan_shards(grid, out, shards)
    for shard, reason in unusable.items():
        warnings.warn(f"{shard_path(out, shard)}: {reason}; counted as missing, recomputing it", stacklevel=3)
    return todo


def shards_to_run(grid: Grid, out: Path, shards: Iterable[int] | None = None) -> list[int]:
    """The shards still missing from the store: all of the grid's, or those of ``shards`` (each once, in order);
    a shard whose file is unusable is missing. Raises ``ValueError`` for an index outside the grid."""
    return plan_shards(grid, out, shards)[0]


def store_shard(grid: Grid, out: Path, shard: int, arrays: dict[str, np.ndarray]) -> None:
    """Write a finished shard into the store, stamped (key ``code``) with :func:`computed_by` (so a store
    resumed by other code or on another device says so in its report), then drop its checkpoint. A result
    that is not this grid's shard (:func:`result_problem`) is refused (``ValueError``)."""
    missing = [key for key in SHARD_KEYS if key not in arrays]
    problem = f"it lacks {missing}" if missing else result_problem(grid, shard, arrays)
    if problem is not None:
        raise ValueError(f"shard {shard}: not stored: {problem}")
    write_atomic(shard_path(out, shard), {**arrays, "code": np.array(computed_by())})
    partial_path(out, shard).unlink(missing_ok=True)


# --- checkpoints -----------------------------------------------------------------------------------------------


def checkpoint_episodes(out: Path, shard: int) -> int:
    """Episodes done in the shard's checkpoint (0 if there is none or it cannot be read): for progress bars."""
    try:
        return Checkpoint.episodes_in(partial_path(out, shard))
    except Checkpoint.UNREADABLE:
        return 0


# --- opening, continuing -----------------------------------------------------------------------------------------


def open_store(grid: Grid, out: Path, continued_from: dict[str, Any] | None = None) -> None:
    """Create the store, or check that an existing one belongs to the same grid (``continued_from``: the store
    it was continued from, recorded in a new manifest; see :func:`continue_store`), holding its lock
    (:func:`lock_store`; a caller that writes into the store holds it for as long).

    Refused (:class:`StoreMismatchError`, naming the keys that differ) before anything is removed: a store of
    another grid, a manifest that is not a store's, and a folder without a manifest whose shard files or
    checkpoints are of another grid (or do not say which). Then temp files left by a run killed while writing
    a shard or a checkpoint are removed, and so are the checkpoints of shards already stored (killed between
    the two writes).
    """
    out = Path(out)
    with lock_store(out):
        manifest = out / "manifest.json"
        record = {"fingerprint": grid.fingerprint(), "num_shards": grid.num_shards, "config": grid.config}
        if continued_from is not None:
            record["continued_from"] = continued_from
        exists = manifest.exists()
        if exists:
            _check_manifest(grid, out)
        else:
            _check_adoptable(grid, out)
        for stale in [*(out / "shards").glob("*.tmp"), *(out / "partial").glob("*.tmp")]:
            stale.unlink(missing_ok=True)
        for done in (out / "partial").glob("shard_*.npz"):
            shard = int(done.stem.removeprefix("shard_")) if done.stem.removeprefix("shard_").isdigit() else -1
            if 0 <= shard < grid.num_shards and shard_path(out, shard).exists():
                try:
                    check_shard_file(grid, out, shard)
                except UnusableShardError:
                    continue  # the stored file is unusable: the checkpoint still counts
                done.unlink(missing_ok=True)
        if not exists:
            write_text_atomic(manifest, json.dumps(record, indent=2) + "\n")  # keep the file order: it orders the runs


def _check_manifest(grid: Grid, out: Path) -> None:
    try:
        old = read_manifest(out)
    except NotAStoreError as err:
        raise StoreMismatchError(f"{err}; use another --out folder, or remove that manifest.json") from None
    if "parts" in old:
        raise StoreMismatchError(f"{out} is a report over other stores, not a store; use another --out folder")
    if old.get("fingerprint") != grid.fingerprint():
        differ = _differences_text(old["config"], grid.config) or "fingerprint"
        raise StoreMismatchError(
            f"{out} holds results of a different grid (differing: {differ}; fingerprint {old.get('fingerprint')} "
            f"there, {grid.fingerprint()} here); use another --out folder"
        )


def _check_adoptable(grid: Grid, out: Path) -> None:
    """A folder without a manifest becomes this grid's store only if no shard file or checkpoint in it is of
    another grid or of no stated grid (an unreadable file is counted as missing and recomputed)."""
    mine = grid.fingerprint()
    foreign = []
    for path in sorted((out / "shards").glob("shard_*.npz")):
        try:
            with np.load(path) as data:
                found = str(data["grid_fingerprint"]) if "grid_fingerprint" in data.files else None
        except UNREADABLE:
            continue
        if found != mine:
            foreign.append((path, found))
    for path in sorted((out / "partial").glob("shard_*.npz")):
        try:
            found = Checkpoint.grid_of(path)
        except UNREADABLE:
            continue
        if found != mine:
            foreign.append((path, found))
    if foreign:
        path, found = foreign[0]
        whose = (
            f"of the grid {found}" if found else "that do not say which grid they are of (stored by an older version)"
        )
        raise StoreMismatchError(
            f"{out} has no manifest.json but holds {len(foreign)} shard or checkpoint file(s) {whose}, not of "
            f"this grid ({mine}), e.g. {path.relative_to(out)}; use another --out folder"
        )


def continue_store(grid: Grid, out: str | Path, source: str | Path) -> list[int]:
    """Open the store ``out`` of ``grid`` and seed it from the finished store ``source`` of the same grid at
    fewer episodes: every shard of ``source`` that ``out`` has neither stored nor checkpointed becomes the
    checkpoint (``out/partial/``) from which :func:`~sb3_i2nac.sweep.executors.run_grid`'s local executor
    continues it. Returns the shards seeded; a shard file of ``source`` that is unusable (:func:`read_shard`)
    is not seeded, with a warning (its shard starts from episode 0). Raises :class:`StoreMismatchError` when
    ``source`` holds another grid (anything but the episode count differs), :class:`NotAStoreError` when it
    is not a store, ``ValueError`` when it is not shorter or a shard lacks the final states."""
    out, source = Path(out), Path(source)
    manifest = read_manifest(source)
    shorter = manifest["config"]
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
    short_grid = manifest_grid(source, manifest)
    origin = {"store": str(source), "episodes": done, "fingerprint": manifest.get("fingerprint")}
    seeded = []
    with lock_store(out):
        open_store(grid, out, continued_from=origin)
        for shard in missing_shards(grid, out):
            if partial_path(out, shard).exists() or not shard_path(source, shard).exists():
                continue
            try:
                arrays = read_shard(short_grid, source, shard)
            except UnusableShardError as err:
                warnings.warn(f"{err}; not continued: shard {shard} starts from episode 0", stacklevel=2)
                continue
            missing = [key for key in FINAL_KEYS if key not in arrays]
            if missing:
                raise ValueError(f"{shard_path(source, shard)}: cannot be continued (lacks {missing})")
            runs = grid.shard_runs(shard)
            population = population_for(grid, runs)
            population.continue_from(
                done, arrays["diverged_episode"], arrays["diverged_quantity"],
                arrays["final_theta"], arrays["final_w"], arrays["final_v"],
            )  # fmt: skip
            rewards = np.full((len(runs), grid.episodes), np.nan)
            rewards[:, :done] = arrays["rewards"]
            identity = checkpoint_identity(grid, shard)
            Checkpoint.of(population, rewards, identity).write(partial_path(out, shard))
            seeded.append(shard)
    return seeded


# --- readers ---------------------------------------------------------------------------------------------------


def _refuse_report_of_parts(out: Path, manifest: dict[str, Any]) -> None:
    """A folder that ``i2nac-sweep report`` wrote over several stores has a manifest but no shards."""
    if "parts" in manifest:
        stores = ", ".join(str(part.get("store")) for part in manifest["parts"])
        raise NotAStoreError(f"{out} is a report over the stores {stores}, not a store; read those")


def _store_grid(out: Path) -> Grid:
    manifest = read_manifest(out)
    _refuse_report_of_parts(out, manifest)
    return manifest_grid(out, manifest)


def store_status(out: str | Path) -> dict[str, Any]:
    """Where a results folder stands, computing nothing: its grid, the finished shards, the shard files that
    are unusable (unreadable, or not this grid's shard: counted as missing, recomputed by the next run), and
    for every shard in flight its checkpoint's episode, learners, how many of them diverged so far, and whether
    this checkout's code would continue it (a checkpoint is continued only by the code that wrote it)."""
    out = Path(out)
    grid = _store_grid(out)
    finished, unusable = stored_shards(grid, out)
    done = set(finished)
    this_code = {computed_by()}  # a checkpoint's "code" identity
    in_flight = []
    for shard in (i for i in range(grid.num_shards) if i not in done):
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
        "finished_shards": len(finished),
        "unusable_shards": [
            {"shard": shard, "file": str(shard_path(out, shard)), "reason": reason}
            for shard, reason in unusable.items()
        ],
        "in_flight": in_flight,
        "this_code": code_fingerprint(),
    }


def load_results(out: str | Path, grid: Grid | None = None) -> dict[str, Any]:
    """All sound shards of a store (:func:`read_shard`), concatenated in run order (:data:`RUN_ARRAYS`), with
    the manifest's config; ``unusable_shards`` maps the shards whose file is unusable to why (counted as
    missing). ``grid``: the store's grid, if known (:class:`StoreMismatchError` if it is another)."""
    out = Path(out)
    manifest = read_manifest(out)
    _refuse_report_of_parts(out, manifest)
    mine = manifest_grid(out, manifest)
    if grid is not None and grid.fingerprint() != mine.fingerprint():
        raise StoreMismatchError(
            f"{out} holds results of another grid ({mine.fingerprint()}, not {grid.fingerprint()})"
        )
    grid = mine
    parts: dict[str, list[np.ndarray]] = {key: [] for key in RUN_ARRAYS}
    computed: dict[str, int] = {}
    unusable: dict[int, str] = {}
    for i in range(grid.num_shards):
        if not shard_path(out, i).exists():
            continue
        try:
            data = read_shard(grid, out, i)
        except UnusableShardError as err:
            unusable[i] = err.reason
            continue
        for key in RUN_ARRAYS:
            if key in data:
                parts[key].append(data[key])
            elif key == "run_keys":  # a shard stored before shards carried their keys
                parts[key].append(grid.run_keys(data["runs"]))
            else:  # FINAL_KEYS of a shard stored before final states were: nothing to export
                parts[key].append(np.full((len(data["runs"]), 0), np.nan))
        code = str(data["code"]) if "code" in data else "unrecorded"  # shards stored before the stamp
        computed[code] = computed.get(code, 0) + 1
    if not parts["runs"]:
        why = ""
        if unusable:
            first = min(unusable)
            why = f" ({len(unusable)} shard file(s) unusable, e.g. {shard_path(out, first)}: {unusable[first]})"
        raise NotAStoreError(f"{out} holds no finished shard yet{why}")
    for key in FINAL_KEYS:  # shards with and without final states: the old ones get nan rows
        width = max(part.shape[1] for part in parts[key])
        parts[key] = [np.pad(p, ((0, 0), (0, width - p.shape[1])), constant_values=np.nan) for p in parts[key]]
    arrays: dict[str, Any] = {key: np.concatenate(value) for key, value in parts.items()}
    arrays["config"] = manifest["config"]
    arrays["num_shards"] = grid.num_shards
    arrays["finished_shards"] = len(parts["runs"])
    arrays["unusable_shards"] = unusable
    arrays["computed_by"] = computed  # the shards' code stamps (computed_by) -> number of shards
    arrays["continued_from"] = manifest.get("continued_from")  # the shorter store it continues, or None
    return arrays


def model_file(path: str | Path) -> Path:
    """Where :func:`export_run` saves a model given ``path``: with ``.zip`` appended when it has no suffix (as
    SB3's ``save`` does). ``ValueError`` for a folder."""
    given = Path(path)
    path = given.with_name(given.name + ".zip") if given.suffix == "" else given
    for candidate in (given, path):
        if candidate.is_dir():
            raise ValueError(f"{candidate} is a folder; give the model file's path (.zip)")
    return path


def export_run(out: str | Path, set_index: int, run: int, path: str | Path | None = None, **kwargs: Any) -> Any:
    """Run ``run`` (0..runs-1) of set ``set_index`` (``sets.csv``'s ``set``) of a store as an SB3 model.

    The model (:func:`sb3_i2nac.convert.to_model`) holds the run's final ``theta``, ``w`` and
    ``v``, its step sizes, critic and random stream, and an episode count of the grid's episodes; it is saved
    to :func:`model_file` ``(path)`` if given. A diverged run, a shard not finished or unusable, or a store
    whose shards predate stored final states, raises ``ValueError``; ``kwargs`` go to the model.
    """
    out = Path(out)
    grid = _store_grid(out)
    if not 0 <= set_index < len(grid.sets):
        raise ValueError(f"--set must be in 0..{len(grid.sets) - 1}, got {set_index}")
    if not 0 <= run < grid.runs:
        raise ValueError(f"--run must be in 0..{grid.runs - 1}, got {run}")
    target = None if path is None else model_file(path)
    index = set_index * grid.runs + run
    shard = index // grid.shard_size
    if not shard_path(out, shard).exists():
        raise ValueError(f"shard {shard} (set {set_index}, run {run}) is not finished in {out}")
    try:
        data = read_shard(grid, out, shard)
    except UnusableShardError as err:
        raise ValueError(f"{err}; rerun the grid into {out} to recompute it") from None
    row = int(np.flatnonzero(data["runs"] == index)[0])
    if any(key not in data for key in FINAL_KEYS):
        raise ValueError(f"{shard_path(out, shard)} was stored before runs' final states were: rerun it to export")
    if int(data["diverged_episode"][row]) >= 0:
        raise ValueError(f"set {set_index}, run {run} diverged in episode {int(data['diverged_episode'][row])}")
    final = {key: data[key][row] for key in FINAL_KEYS}
    population = population_for(grid, np.array([index]))
    population.theta[0], population.w[0], population.v[0] = final["final_theta"], final["final_w"], final["final_v"]
    population.episode = grid.episodes
    model = to_model(population, 0, **kwargs)
    if target is not None:
        model.save(target)
    return model
