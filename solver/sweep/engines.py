"""Where a sweep's runs execute: ``local`` (a process pool on this machine) or ``ray`` (a Ray cluster).

Both call ``on_row(row)`` in the parent for every finished run, in completion order; the table is
sorted by run afterwards, so it does not depend on the engine, the worker count or the timing.

local
    ``workers`` processes (default: every core), forked from a ``forkserver`` that imported
    taskspec once (never a fork of the parent, which may hold threads: the GUI's, tqdm's), one
    :class:`~.worker.Worker` each (the robot models built once per process). Each worker writes its own run files, so a run that finished is kept even if the
    parent dies. BLAS is held to one thread per process: two workers on two cores, not four threads
    fighting over them. Workers ignore SIGINT: Ctrl-C reaches the parent, which stops the pool.

ray
    ``workers`` actors (default: every CPU of the cluster), one Worker each, fed batches of
    indices, at most two batches in flight per actor. A batch is sized to a few runs so that the
    per-task overhead (a few ms) is well under 5% of a 2 s run while the tail stays short. The
    parent writes the run files (the actors may be on machines that do not share its disk).
    ``address``: a cluster (``ray start --head`` prints it), or ``RAY_ADDRESS``; none: a local Ray
    runtime with ``workers`` CPUs, shut down at the end.
"""

from __future__ import annotations

import math
import os
import signal
import socket
from collections.abc import Callable
from pathlib import Path

from .definition import Sweep
from .store import RunStore
from .worker import Worker

LOCAL_OBJECT_STORE = 128 << 20
"""[bytes] a local Ray runtime's object store: rows are small; Ray's default takes 30% of the memory"""
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


class EngineError(RuntimeError):
    """An engine cannot start (ray missing, a cluster unreachable); the message says why."""


# --------------------------------------------------------------------------- local

_WORKER = None
_STORE: RunStore | None = None


def _init_local(sweep: Sweep, out: str) -> None:
    global _WORKER, _STORE
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER = Worker(sweep)
    _STORE = RunStore(Path(out))


def _run_local(index: int) -> dict:
    row = _WORKER.run(index)
    _STORE.write(row)
    return row


def run_local(sweep: Sweep, indices: list[int], out: Path, on_row: Callable[[dict], None], *,
              workers: int | None = None) -> None:
    import multiprocessing as mp

    workers = max(1, min(workers or os.cpu_count() or 1, len(indices) or 1))
    saved = {k: os.environ.get(k) for k in ONE_THREAD}
    os.environ.update(ONE_THREAD)  # inherited by the spawned workers, before their numpy loads
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload([__name__])  # taskspec imported once, in the server: each worker forks ready
    pool = ctx.Pool(workers, initializer=_init_local, initargs=(sweep, str(out)))
    try:
        for row in pool.imap_unordered(_run_local, indices, chunksize=1):
            on_row(row)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


# --------------------------------------------------------------------------- ray


def check_address(address: str | None) -> str | None:
    """The cluster address to use (``address``, else ``RAY_ADDRESS``; None: a local runtime), after a TCP
    connect to it: an unreachable address is an error now, not a hang inside ray.init."""
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address is None or address in ("auto", "local"):
        return None if address == "local" else address
    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise EngineError(f"--address: '{address}' is not HOST:PORT (ray start --head prints the address)")
    try:
        with socket.create_connection((host, int(port)), timeout=5.0):
            pass
    except OSError as e:
        raise EngineError(f"--address: cannot reach the Ray cluster at {host}:{port}: {e.strerror or e}") from None
    return address


def ray_module():
    try:
        import ray
    except ImportError:
        raise EngineError("--engine ray: ray is not installed (pip install 'taskspec[ray]')") from None
    return ray


def batch_size(n: int, actors: int) -> int:
    """Runs per Ray task: about 4 batches per actor, at most 8 runs each, at least 1."""
    return max(1, min(8, math.ceil(n / max(1, actors * 4))))


def run_ray(sweep: Sweep, indices: list[int], out: Path, on_row: Callable[[dict], None], *,
            workers: int | None = None, address: str | None = None) -> None:
    ray = ray_module()
    started = False
    if not ray.is_initialized():
        kw = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
        if address is None:
            ray.init(num_cpus=workers or os.cpu_count(), object_store_memory=LOCAL_OBJECT_STORE,
                     runtime_env={"env_vars": ONE_THREAD}, **kw)
        else:
            ray.init(address=address, runtime_env={"env_vars": ONE_THREAD}, **kw)
        started = True
    store = RunStore(out)
    actors = []
    try:
        n_actors = max(1, min(workers or int(ray.cluster_resources().get("CPU", 1)), len(indices) or 1))
        Actor = ray.remote(num_cpus=1)(_RayWorker)
        actors = [Actor.remote(sweep) for _ in range(n_actors)]
        b = batch_size(len(indices), n_actors)
        batches = [indices[i:i + b] for i in range(0, len(indices), b)]
        pending: dict = {}
        free = [a for a in actors for _ in range(2)]
        while batches or pending:
            while batches and free:
                a = free.pop()
                pending[a.run.remote(batches.pop(0))] = a
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                free.append(pending.pop(ref))
                for row in ray.get(ref):
                    store.write(row)
                    on_row(row)
    finally:
        for a in actors:
            ray.kill(a)
        if started:
            ray.shutdown()


class _RayWorker:
    """A Ray actor around one :class:`~.worker.Worker`."""

    def __init__(self, sweep: Sweep):
        self.worker = Worker(sweep)

    def run(self, indices: list[int]) -> list[dict]:
        return [self.worker.run(i) for i in indices]


ENGINES = ("local", "ray")

__all__ = ["ENGINES", "EngineError", "batch_size", "check_address", "ray_module", "run_local", "run_ray"]
