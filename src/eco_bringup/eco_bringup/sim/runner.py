"""Where lockstep jobs run (local processes or a Ray cluster), with resume and progress.

A job is a plain card (eco_bringup.sim.sweep.SweepJob); its row depends only on the card,
so every backend and worker count gives the same rows for the same seeds. Finished rows
are appended to <out>/rows.partial.jsonl as they arrive (one line each, flushed), so an
interrupted sweep resumes by skipping the jobs whose key is there; the final rows go to
<out>/rows.parquet (pyarrow) and the partial file is removed.

Backends:
- local (default): the jobs in this process (1 worker) or a forkserver pool; needs no Ray.
- ray: `ray.init(address)` — an existing cluster with --address (its nodes need this
  workspace's environment), else a local Ray with `workers` CPUs. Ray is the optional
  dependency group requirements-ray.txt (`make setup-ray`).
"""
from __future__ import annotations

import json
import multiprocessing
import signal
import time
from collections.abc import Callable, Iterator
from pathlib import Path

BACKENDS = ('local', 'ray')
PARTIAL = 'rows.partial.jsonl'
ROWS = 'rows.parquet'


class BackendError(RuntimeError):
    """The backend cannot run (Ray missing, cluster unreachable): one clear line."""


def _worker_init() -> None:
    # a worker is stopped by the pool's SIGTERM; whatever the parent's handlers were (an
    # eco-run guard that ignores late signals, say), the worker takes the default action
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)


def _local(run_job: Callable, jobs: list, workers: int) -> Iterator:
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            yield run_job(job)
        return
    # forkserver, not fork: a fork of a process that has threads (DDS, a Timer, casadi's
    # pool) can inherit a held lock and hang. The server imports the job's module once and
    # the workers fork from it with that module loaded; what the job imports lazily (the
    # planner plugin and casadi, cantools) each worker imports on its first job.
    ctx = multiprocessing.get_context('forkserver')
    ctx.set_forkserver_preload([run_job.__module__])
    pool = ctx.Pool(min(workers, len(jobs)), initializer=_worker_init)
    try:
        yield from pool.imap_unordered(run_job, jobs)
    except BaseException:
        pool.terminate()
        raise
    else:
        pool.close()
    finally:
        pool.join()


def _ray(run_job: Callable, jobs: list, workers: int, address: str | None) -> Iterator:
    try:
        import ray
    except ImportError:
        raise BackendError('--backend ray needs the optional dependency ray '
                           '(make setup-ray, or pip install -r requirements-ray.txt)') from None
    started_here = not ray.is_initialized()
    if started_here:
        # A cluster started here runs its workers at the sweep's own priority: Ray's
        # default (nice 15) let two busy processes beside it stretch 2 jobs from 25 s to
        # 170 s. A cluster given by --address keeps its own configuration.
        kwargs = {'address': address} if address else {
            'num_cpus': workers, 'include_dashboard': False,
            '_system_config': {'worker_niceness': 0}}
        try:
            ray.init(log_to_driver=False, logging_level='ERROR', **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as err:
            raise BackendError(f'ray.init({address or "local"}): {err}') from None
    try:
        remote = ray.remote(num_cpus=1, max_retries=1)(run_job)
        pending = [remote.remote(job) for job in jobs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
        if started_here:
            ray.shutdown()


def execute(run_job: Callable, jobs: list, *, backend: str = 'local', workers: int = 2,
            address: str | None = None) -> Iterator:
    """Yield run_job(job) results as they finish (in any order)."""
    if backend == 'local':
        if address:
            raise BackendError('--address is for --backend ray')
        return _local(run_job, jobs, workers)
    if backend == 'ray':
        return _ray(run_job, jobs, workers, address)
    raise BackendError(f'unknown backend {backend!r} (known: {", ".join(BACKENDS)})')


# ------------------------------------------------------------------------- row storage

def finished_rows(out_dir: Path) -> dict[str, dict]:
    """Rows already finished in out_dir (rows.parquet and the partial file), by job key."""
    rows: dict[str, dict] = {}
    final = out_dir / ROWS
    if final.is_file():
        for row in read_parquet(final):
            rows[row['job']] = row
    partial = out_dir / PARTIAL
    if partial.is_file():
        for line in partial.read_text().splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                continue  # the last line of an interrupted write
            rows[row['job']] = row
    return rows


class RowLog:
    """Append-only log of finished rows (one JSON line each, flushed)."""

    def __init__(self, out_dir: Path):
        out_dir.mkdir(parents=True, exist_ok=True)
        self.path = out_dir / PARTIAL
        self._fh = open(self.path, 'a')

    def add(self, row: dict) -> None:
        self._fh.write(json.dumps(row, default=str) + '\n')
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()


def _require_pyarrow():
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise BackendError('rows.parquet needs pyarrow (pip install -r requirements.txt)') \
            from None
    return pyarrow


def write_parquet(rows: list[dict], columns: tuple[str, ...], path: Path) -> Path:
    """Rows as a Parquet table with the given column order (None is null)."""
    pa = _require_pyarrow()
    table = pa.Table.from_pylist([{c: _plain(r.get(c)) for c in columns} for r in rows])
    tmp = path.with_suffix('.tmp')
    pa.parquet.write_table(table, tmp)
    tmp.replace(path)
    return path


def read_parquet(path: Path) -> list[dict]:
    pa = _require_pyarrow()
    return pa.parquet.read_table(path).to_pylist()


def _plain(value):
    """Parquet needs one type per column: a grid value of mixed type is stored as text."""
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True, default=str)
    return value


# ---------------------------------------------------------------------------- progress

class ProgressBar:
    """A rich progress bar with the elapsed time and an ETA (or nothing)."""

    def __init__(self, total: int, enabled: bool, label: str = 'lockstep runs',
                 done: int = 0):
        self.progress = None
        if enabled and total:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
            self.progress = Progress(TextColumn(label), BarColumn(), MofNCompleteColumn(),
                                     TimeElapsedColumn(), TextColumn('ETA'),
                                     TimeRemainingColumn(), TextColumn('{task.description}'))
            self.task = self.progress.add_task('', total=total, completed=done)
            self.progress.start()

    def advance(self, description: str) -> None:
        if self.progress is not None:
            self.progress.update(self.task, advance=1, description=description)

    def stop(self) -> None:
        if self.progress is not None:
            self.progress.stop()


def run_all(run_job: Callable, jobs: list, out_dir: Path, *, backend: str, workers: int,
            address: str | None, progress: bool, describe: Callable[[dict], str],
            columns: tuple[str, ...]) -> tuple[list[dict], int, float]:
    """Run the jobs not finished in out_dir; return (all rows in job order, how many were
    skipped as finished earlier, wall time of this call)."""
    started = time.perf_counter()
    done = finished_rows(out_dir)
    todo = [job for job in jobs if job.key not in done]
    bar = ProgressBar(len(jobs), progress, done=len(jobs) - len(todo))
    log = RowLog(out_dir)
    try:
        for _index, row in execute(run_job, todo, backend=backend, workers=workers,
                                   address=address):
            done[row['job']] = row
            log.add(row)
            bar.advance(describe(row))
    finally:
        bar.stop()
        log.close()
    rows = [done[job.key] for job in jobs if job.key in done]
    write_parquet(rows, columns, out_dir / ROWS)
    (out_dir / PARTIAL).unlink(missing_ok=True)
    return rows, len(jobs) - len(todo), time.perf_counter() - started
