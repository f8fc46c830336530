"""numba compilation cached on disk in a folder named after the code it compiles.

numba's own cache (``cache=True``) keys a function by the file it is written in; a kernel inlined into, or
called from, a function of another file is not part of that key, so an edit of it would load stale machine
code. :func:`cached` instead points numba's cache at one folder per version of a whole set of source files
(a hash of their bytes and of numba's and numpy's versions): any edit of any of them compiles afresh.
``SB3_I2NAC_CACHE_DIR`` (or ``NUMBA_CACHE_DIR``) moves the folders' root (default ``~/.cache/sb3_i2nac``).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numba import njit


def cache_folder(name: str, files: Iterable[Path]) -> str:
    """``<root>/<name>-<16 hex digits of the hash of files' bytes and numba's and numpy's versions>``."""
    digest = hashlib.sha256(f"numba {numba.__version__} numpy {np.__version__}".encode())
    for path in sorted(Path(f) for f in files):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    base = os.environ.get("SB3_I2NAC_CACHE_DIR") or os.environ.get("NUMBA_CACHE_DIR")
    root = Path(base) if base else Path.home() / ".cache" / "sb3_i2nac"
    return str(root / f"{name}-{digest.hexdigest()[:16]}")


def cached(folder: str, decorator: Callable[[Callable], Any]) -> Callable[[Callable], Any]:
    """``decorator`` (a numba decorator made with ``cache=True``) with its cache in ``folder``.

    numba picks a function's cache locator when the function is decorated, from ``numba.config.CACHE_DIR``:
    it is set to ``folder`` for that moment only, so the user's own numba functions keep their cache.
    """

    def decorate(function: Callable) -> Any:
        saved = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = folder
        try:
            return decorator(function)
        finally:
            numba.config.CACHE_DIR = saved

    return decorate


#: a kernel of the envs (the pendulum's transition, the vectorised env's step), cached in a folder named after
#: every file of this package: the engine compiles the transition into its own kernels too (sb3_i2nac.kernels)
ENV_FILES = tuple(sorted(Path(__file__).parent.glob("*.py")))
env_kernel = cached(cache_folder("envs", ENV_FILES), njit(cache=True, nogil=True))
