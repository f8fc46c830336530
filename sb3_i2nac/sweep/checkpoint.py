"""A shard in flight as a file (:class:`Checkpoint`), and the atomic writes every file of a store goes through.

The checkpoint's one reader and writer, imported by both the shard runner (:mod:`sb3_i2nac.sweep.shard`, which
writes checkpoints while a shard runs and resumes from them) and the store (:mod:`sb3_i2nac.sweep.store`, which
seeds, lists and cleans them), so neither imports the other for it. numpy only: no engine.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from sb3_i2nac.sweep.records import divergence_record_of

if TYPE_CHECKING:
    from sb3_i2nac.sweep.engine import Population

__all__ = ["FILE_MODE", "UNREADABLE", "Checkpoint", "write_atomic", "write_text_atomic"]

#: what reading a file that is missing, truncated, corrupt or not an ``.npz`` raises
UNREADABLE: tuple[type[BaseException], ...] = (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile)


def _file_mode() -> int:
    """The mode ``open()`` gives a new file: 0o666 less the umask (``mkstemp``'s files are 0o600)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


#: the mode of the store's files (read once, at import: the umask is process-wide)
FILE_MODE = _file_mode()


def write_atomic(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write an ``.npz`` so that the file either does not exist or is complete (mode as ``open()`` gives)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        os.fchmod(fd, FILE_MODE)
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write a text file (the manifest) as :func:`write_atomic` writes an ``.npz``."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        os.fchmod(fd, FILE_MODE)
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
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
    UNREADABLE: ClassVar[tuple[type[BaseException], ...]] = UNREADABLE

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

    @staticmethod
    def grid_of(path: Path) -> str:
        """The fingerprint of the grid the file's checkpoint belongs to, reading that one entry only."""
        with np.load(path) as data:
            return str(data["identity/grid"])

    @classmethod
    def read(cls, path: Path) -> Checkpoint:
        """Read the file; raises one of :attr:`UNREADABLE` when it is missing, truncated or not a checkpoint."""
        with np.load(path) as data:
            identity = {key.split("/", 1)[1]: str(data[key]) for key in data.files if key.startswith("identity/")}
            state = {key.split("/", 1)[1]: data[key] for key in data.files if key.startswith("population/")}
            return cls(identity, state, data["rewards"])
