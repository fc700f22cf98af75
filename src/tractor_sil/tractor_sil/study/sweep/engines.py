"""The engines that run a sweep's runs: worker processes on this machine (:func:`local_engine`,
:func:`pooled_engine`, started with ``spawn``) or a Dask distributed cluster (:func:`dask_engine`);
each hands the rows back as the runs finish.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

from tractor_common.errors import ConfigError
from tractor_sil.study.sweep.runs import execute
from tractor_sil.study.sweep.spec import RunSpec


def local_engine(workers: int) -> Callable[[Sequence[RunSpec]], Iterator[dict[str, Any]]]:
    """Worker processes on this machine (no server): rows as runs finish."""

    def run_all(runs: Sequence[RunSpec]) -> Iterator[dict[str, Any]]:
        if workers <= 1:
            for run in runs:
                yield execute(run)
            return
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        # spawn: workers start clean (no inherited threads or signal handlers), at ~0.5 s each.
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_start_worker) as pool:
            yield from _pool_results(pool, runs)

    return run_all


def _pool_results(pool: Any, runs: Sequence[RunSpec]) -> Iterator[dict[str, Any]]:
    """Rows as the pool's workers finish them; what is not started yet is cancelled if the
    caller stops early (Ctrl-C)."""
    from concurrent.futures import as_completed

    futures = [pool.submit(execute, run) for run in runs]
    try:
        for future in as_completed(futures):
            yield future.result()
    finally:
        for future in futures:
            future.cancel()


def pooled_engine(workers: int) -> Callable[[Sequence[RunSpec]], Iterator[dict[str, Any]]]:
    """Like :func:`local_engine`, but its worker processes are started once and serve every
    call until ``close()``: for a caller that runs many small batches (a tuning study's trials),
    which would otherwise pay the workers' start for each."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    if workers <= 1:
        return local_engine(1)
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_start_worker)

    def run_all(runs: Sequence[RunSpec]) -> Iterator[dict[str, Any]]:
        yield from _pool_results(pool, runs)

    run_all.close = lambda: pool.shutdown(wait=True, cancel_futures=True)  # type: ignore[attr-defined]
    return run_all


def _start_worker() -> None:
    """Workers ignore Ctrl-C (the sweep process decides, and its finished rows are kept), and
    end with the sweep process however it ends: killed, it leaves no workers behind (they
    would otherwise wait for work forever)."""
    import multiprocessing
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=_exit_when_gone, args=(parent.sentinel,), name="exit with the sweep", daemon=True).start()


def _exit_when_gone(parent_sentinel: int) -> None:
    import multiprocessing.connection
    import os

    multiprocessing.connection.wait([parent_sentinel])  # ready once the sweep process has ended
    os._exit(1)


def dask_engine(address: str, timeout: float = 10.0) -> Callable[[Sequence[RunSpec]], Iterator[dict[str, Any]]]:
    """A Dask distributed cluster (``dask scheduler`` and ``dask worker`` processes, dask-jobqueue
    on SLURM/PBS, dask-kubernetes): its futures, ``as_completed`` and retries for lost workers."""
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise ConfigError(f"--scheduler {address}: Dask distributed is not installed (pip install distributed)") from exc
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise ConfigError(f"--scheduler {address}: cannot reach the Dask scheduler within {timeout:g} s: {exc}") from exc

    def run_all(runs: Sequence[RunSpec]) -> Iterator[dict[str, Any]]:
        if not runs:
            return
        futures = client.map(execute, list(runs), retries=2, pure=False)
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)

    run_all.close = client.close  # type: ignore[attr-defined]
    return run_all
