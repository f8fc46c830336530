"""The progress bar of a sweep, in learner-steps: shown by both executors (:mod:`sb3_i2nac.sweep.executors`,
:mod:`sb3_i2nac.sweep.ray_executor`), which import it from here, not from each other."""

from __future__ import annotations

from typing import Any

__all__ = ["progress_bar"]


class _Quiet:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def progress_bar(total: int, enabled: bool) -> Any:
    """A bar of ``total`` learner-steps (``update(n)``, ``close()``; tqdm), or one that shows nothing."""
    if not enabled:
        return _Quiet()
    from tqdm import tqdm

    return tqdm(total=total, unit=" learner-steps", unit_scale=True, smoothing=0.1, mininterval=1.0)
