"""How the kernels are compiled: numba, float64, no fast-math, cached on disk per version of the code.

The cache folder is named after a hash of every file whose code the kernels compile in — this package, the
drivers' entry points (:mod:`sb3_i2nac.i2nac_kernels`, :mod:`sb3_i2nac.sweep.engine_kernels`) and the envs'
kernels the engine steps (:data:`envs._jit.ENV_FILES`) — so an edit of an inlined kernel never loads stale
machine code (see :mod:`envs._jit`). ``SB3_I2NAC_CACHE_DIR`` (or ``NUMBA_CACHE_DIR``) moves the folder.
"""

from __future__ import annotations

from pathlib import Path

from numba import guvectorize, njit, vectorize

from envs._jit import ENV_FILES, cache_folder, cached

_PACKAGE = Path(__file__).resolve().parent.parent
#: the files compiled into the kernels (their hash names the cache folder)
KERNEL_FILES = (
    *sorted(Path(__file__).resolve().parent.glob("*.py")),
    _PACKAGE / "i2nac_kernels.py",
    _PACKAGE / "sweep" / "engine_kernels.py",
    *ENV_FILES,
)
CACHE_DIR = cache_folder("kernels", KERNEL_FILES)

#: a kernel: compiled, cached, inlined into its callers at numba's IR level (LLVM does not inline across
#: numba's separately compiled functions, and a call per equation per step costs more than the equation)
kernel = cached(CACHE_DIR, njit(cache=True, nogil=True, inline="always", error_model="numpy"))
#: an entry point called from Python (a driver's step): compiled and cached, not inlined
entry = cached(CACHE_DIR, njit(cache=True, nogil=True, error_model="numpy"))
#: a driver's step called from Python that allocates nothing: compiled without numba's reference counting
#: (``_nrt=False``), which costs an atomic incref/decref call per array a kernel inlined into it receives (half
#: of a learner step's time in a plain loop, measured; the parallel engine loop showed no such cost)
hot = cached(CACHE_DIR, njit(cache=True, nogil=True, error_model="numpy", _nrt=False))
#: a driver's loop over many learners (``prange``)
parallel = cached(CACHE_DIR, njit(cache=True, nogil=True, parallel=True, error_model="numpy"))


def ufunc(signatures: list[str]):
    """A numpy ufunc of a kernel (``numba.vectorize``), cached with the kernels."""
    return cached(CACHE_DIR, vectorize(signatures, cache=True))


def gufunc(signatures: list[str], layout: str):
    """A numpy generalised ufunc of a kernel (``numba.guvectorize``), cached with the kernels."""
    return cached(CACHE_DIR, guvectorize(signatures, layout, cache=True))


def plain(record):
    """``record`` (and every record inside it) as plain tuples: the form a record takes as a kernel's argument.

    numba types a namedtuple argument in Python at every call, a plain tuple in C: a few µs more per call for
    records of the SB3 driver's size (a micro-benchmark of dispatch alone), which it passes once per env step.
    The kernel names the fields again (``LearnerState(*state)``) or unpacks them in the record's order."""
    if isinstance(record, tuple):
        return tuple(plain(x) for x in record)
    return record
