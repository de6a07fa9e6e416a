"""Running the cases of a sweep: serially, on local processes or on Ray.

Every case runs in the same way whatever the backend (:func:`run_case`), and
the rows are put back in the order of the cases, so the table depends on the
cases only. Cases travel in chunks (several cases per task) so that the
scheduling cost stays small against the runs themselves.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import math
import multiprocessing
import os
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Literal

import pyarrow as pa

from rackfeeder.simulation import simulate
from rackfeeder.sweep.cases import Case
from rackfeeder.sweep.table import METRIC_COLUMNS, flatten, to_table

Backend = Literal["serial", "processes", "ray"]
BACKENDS: tuple[str, ...] = ("serial", "processes", "ray")

#: Chunks per worker the cases are split into (more: finer progress and
#: load balance; fewer: less per-task overhead).
CHUNKS_PER_WORKER = 4
#: The largest chunk [cases].
MAX_CHUNK = 64
#: The least computing a task should hold [s]: the cost of scheduling a task
#: (a process-pool or Ray task, about a millisecond) then stays below 1 %.
MIN_TASK_SECONDS = 0.25


def _base_row(case: Case) -> dict[str, Any]:
    """The columns that describe a case (its settings and factors)."""
    row: dict[str, Any] = {
        "case_id": case.case_id,
        "scenario": case.scenario_name(),
        "seed": case.seed,
    }
    row.update(flatten("controller", dataclasses.asdict(case.controller)))
    row.update(flatten("plant", dataclasses.asdict(case.plant)))
    row.update(flatten("factor", case.factors))
    return row


def _failed(row: dict[str, Any], error: str) -> dict[str, Any]:
    row.update(dict.fromkeys(_RESULT_COLUMNS))
    row["moves"] = []
    row["error"] = error
    return row


def run_case(case: Case) -> dict[str, Any]:
    """The table row of one case; an exception of the run goes to ``error``."""
    row = _base_row(case)
    try:
        design = case.design_params()
        row.update(flatten("params", design.to_dict()))
        plant_params = case.resolved_plant_params()
        row.update(flatten("plant_params", plant_params.to_dict()))
        res = simulate(
            case.trajectory(),
            params=design,
            plant_params=plant_params,
            controller=case.controller,
            plant=case.plant,
            seed=case.seed,
        )
    except BaseException as e:  # a Rust panic arrives as a BaseException
        if isinstance(e, (KeyboardInterrupt, SystemExit)):
            raise
        return _failed(row, f"{type(e).__name__}: {e}")
    row.update(dict(res.metrics.items()))
    row["saturated"] = res.saturated
    row["n_samples"] = len(res.t)
    row["moves"] = [dataclasses.asdict(m) for m in res.moves]
    row["error"] = None
    return row


_RESULT_COLUMNS = (*METRIC_COLUMNS, "saturated", "n_samples")


def _run_chunk(chunk: Sequence[tuple[int, Case]]) -> list[tuple[int, dict[str, Any]]]:
    """Runs a chunk of (position, case); returns (position, row)."""
    return [(i, run_case(c)) for i, c in chunk]


def _chunks(indexed: Sequence[tuple[int, Case]], size: int) -> list[list[tuple[int, Case]]]:
    return [list(indexed[i : i + size]) for i in range(0, len(indexed), size)]


def default_workers() -> int:
    """The CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def chunk_size(n_cases: int, workers: int, seconds_per_case: float = 0.0) -> int:
    """Cases per task: about :data:`CHUNKS_PER_WORKER` tasks per worker, but at
    least :data:`MIN_TASK_SECONDS` of runs; at most :data:`MAX_CHUNK` cases."""
    by_count = math.ceil(n_cases / (CHUNKS_PER_WORKER * max(1, workers)))
    by_time = math.ceil(MIN_TASK_SECONDS / seconds_per_case) if seconds_per_case > 0 else 1
    return max(1, min(MAX_CHUNK, max(by_count, by_time)))


def _progress(total: int, enabled: bool) -> Any:
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="run", desc="sweep", disable=not enabled, smoothing=0.1)


def _serial(chunks: list[list[tuple[int, Case]]], **_: Any) -> Iterator[list[tuple[int, dict]]]:
    for ch in chunks:
        yield _run_chunk(ch)


def _processes(
    chunks: list[list[tuple[int, Case]]], workers: int, **_: Any
) -> Iterator[list[tuple[int, dict]]]:
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = {pool.submit(_run_chunk, ch): ch for ch in chunks}
        for fut in cf.as_completed(futures):
            try:
                yield fut.result()
            except cf.process.BrokenProcessPool as e:
                # a worker died (not an exception of a case): its chunk's rows say so
                yield [
                    (i, _failed(_base_row(c), f"worker process died: {e}")) for i, c in futures[fut]
                ]


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as e:
        raise ImportError(
            'backend="ray" needs Ray, an optional extra: pip install "rackfeeder[cluster]"'
        ) from e
    return ray


def _ray(
    chunks: list[list[tuple[int, Case]]], workers: int, address: str | None, **_: Any
) -> Iterator[list[tuple[int, dict]]]:
    ray = _import_ray()
    started = False
    if not ray.is_initialized():
        if address is None:
            ray.init(
                num_cpus=workers,
                include_dashboard=False,
                _node_ip_address="127.0.0.1",
                log_to_driver=False,
            )
        else:
            ray.init(address=address, log_to_driver=False)
        started = True
    try:
        task = ray.remote(num_cpus=1)(_run_chunk)
        pending = [task.remote(ch) for ch in chunks]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
        if started:
            ray.shutdown()


_BACKENDS: dict[str, Callable[..., Iterator[list[tuple[int, dict]]]]] = {
    "serial": _serial,
    "processes": _processes,
    "ray": _ray,
}


def run(
    cases: Sequence[Case],
    backend: Backend = "processes",
    workers: int | None = None,
    progress: bool = True,
    *,
    address: str | None = None,
    chunk: int | None = None,
) -> pa.Table:
    """Runs every case and returns the result table (see :mod:`rackfeeder.sweep.table`).

    ``backend``: ``"serial"`` (this process), ``"processes"`` (``workers``
    local processes, default all CPUs of this process; spawn-safe: a script
    that calls this needs the ``if __name__ == "__main__":`` guard) or
    ``"ray"`` (an existing Ray cluster at ``address``, e.g. ``"auto"``, or a
    local Ray started and stopped for this call with ``workers`` CPUs).
    ``chunk`` cases travel per task (default :func:`chunk_size`, timed on the
    first case, which then runs in this process). A case that
    fails has its exception in the ``error`` column; the sweep goes on. The
    table is the same whatever the backend, worker count and chunk size.
    """
    if backend not in _BACKENDS:
        raise ValueError(f"backend = {backend!r}: expected one of {', '.join(BACKENDS)}")
    cases = list(cases)
    for c in cases:
        if not isinstance(c, Case):
            raise TypeError(f"cases must be rackfeeder.sweep.Case values, got {type(c).__name__}")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ValueError(f"workers = {workers!r}: expected a positive int")
    if backend == "ray":
        _import_ray()
    n_workers = workers if workers is not None else default_workers()
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1):
        raise ValueError(f"chunk = {chunk!r}: expected a positive int")
    todo = list(enumerate(cases))
    rows: list[dict[str, Any] | None] = [None] * len(cases)
    with _progress(len(cases), progress) as bar:
        per_case = 0.0
        if chunk is None and backend != "serial" and todo:
            # the first case runs here and times the chunk size
            t0 = time.perf_counter()
            i, first = todo.pop(0)
            rows[i] = run_case(first)
            per_case = time.perf_counter() - t0
            bar.update(1)
        size = chunk if chunk is not None else chunk_size(len(todo), n_workers, per_case)
        for done in _BACKENDS[backend](_chunks(todo, size), workers=n_workers, address=address):
            for i, row in done:
                rows[i] = row
            bar.update(len(done))
    return to_table([r for r in rows if r is not None])
