"""Where the fits run: joblib on this machine, or joblib's Dask backend on a cluster.

Cross-validation and the grid search always call scikit-learn with ``n_jobs=None`` inside
:func:`fit_backend`; only the joblib backend differs (``loky`` with ``--jobs N`` here, ``dask`` with
``--scheduler``), so a cluster run takes exactly the code path of a local one.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from typing import Any

import joblib
import joblib.parallel

from data_tools.progress import progress_bar

LOCAL = "local"


@contextlib.contextmanager
def fit_backend(jobs: int = 1, scheduler: str | None = None) -> Iterator[str]:
    """Run the enclosed joblib work locally (``jobs`` processes) or on Dask; yields a description.

    ``scheduler`` is a Dask scheduler address (``tcp://host:8786``) or ``"local"`` to start a
    ``distributed.LocalCluster`` of ``jobs`` single-threaded worker processes here.
    """
    if scheduler is None:
        with joblib.parallel_backend("loky", n_jobs=jobs):
            yield f"joblib, {jobs} job(s)"
        return
    from distributed import Client, LocalCluster

    with contextlib.ExitStack() as stack:
        if scheduler == LOCAL:
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=jobs,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            )
            client = stack.enter_context(Client(cluster))
        else:
            try:
                client = stack.enter_context(Client(scheduler, timeout="10s"))
            except OSError as e:
                from aisra.errors import AisraError

                raise AisraError(f"cannot reach the Dask scheduler: {e}", scheduler) from None
        n = len(client.scheduler_info().get("workers", {}))
        with joblib.parallel_backend("dask", n_jobs=-1):
            yield f"dask at {client.scheduler.address}, {n} worker(s)"


@contextlib.contextmanager
def joblib_progress(total: int | None, desc: str, disable: bool = False) -> Iterator[Any]:
    """A tqdm bar on stderr advanced as joblib completes tasks (any backend; main process only)."""
    bar = progress_bar(total, desc, unit="fit", quiet=disable, leave=True)
    original = joblib.parallel.Parallel.print_progress

    seen: dict[int, int] = {}

    def print_progress(self: joblib.parallel.Parallel) -> None:
        done = int(self.n_completed_tasks)
        last = seen.get(id(self), 0)
        step = done - last if done >= last else done  # a new run of the same Parallel
        seen[id(self)] = done
        if step > 0:
            bar.update(step)
        original(self)

    joblib.parallel.Parallel.print_progress = print_progress  # type: ignore[method-assign]
    try:
        yield bar
    finally:
        joblib.parallel.Parallel.print_progress = original  # type: ignore[method-assign]
        bar.close()


__all__ = ["LOCAL", "fit_backend", "joblib_progress"]
