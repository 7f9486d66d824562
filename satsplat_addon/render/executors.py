"""Where batch rendering runs: in this process (the default) or on Ray (``satsplat[cluster]``).

An executor runs one function over a list of work items and yields the results **in item
order**, whatever order they finish in, so what the caller records (the resume manifest) is the
same file as an in-process run's. :func:`make_executor` builds one from the CLI's choice:

* ``inprocess``: a plain loop.
* ``ray``: a local Ray instance (``workers`` CPUs; started here, stopped by :meth:`close`), or
  the cluster at ``address`` (``ray start --head`` prints it; ``auto`` finds a local one). The
  shared data (the model) is put into Ray's object store once; each item is one task (1 CPU).
  A task whose worker dies is retried by Ray; one that still fails is done here, in process,
  after a message. Ray missing, or an address that does not answer: a message, and the
  in-process executor.

Workers import this package: on a cluster it must be installed on every node (the same
version); a local instance gets this checkout on its workers' path.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

EXECUTORS = ("inprocess", "ray")
_PACKAGE_ROOT = str(Path(__file__).resolve().parents[2])


def _say(message: str) -> None:
    print(f"satsplat: {message}", file=sys.stderr, flush=True)


class InProcess:
    """Run every item here, one after the other."""

    name = "inprocess"

    def map(self, fn: Callable, shared, items: Sequence) -> Iterator:
        for item in items:
            yield fn(shared, item)

    def close(self) -> None:
        pass


class RayExecutor:
    """Run items as Ray tasks (see the module docstring); yields results in item order."""

    name = "ray"

    def __init__(self, ray_module, started_here: bool, retries: int = 2):
        self.ray = ray_module
        self.started_here = started_here
        self.retries = retries
        self._remote = {}

    def map(self, fn: Callable, shared, items: Sequence) -> Iterator:
        ray = self.ray
        remote = self._remote.get(fn)
        if remote is None:
            remote = self._remote[fn] = ray.remote(num_cpus=1, max_retries=self.retries)(fn)
        shared_ref = ray.put(shared)
        futures = [remote.remote(shared_ref, item) for item in items]
        for item, future in zip(items, futures):
            try:
                yield ray.get(future)
            except (ray.exceptions.RayError, OSError) as exc:
                # a worker that died after Ray's retries, or a task that raised: do it here
                _say(f"a Ray task failed ({type(exc).__name__}: {str(exc).splitlines()[0][:200]}); "
                     "redoing it in process")
                yield fn(shared, item)

    def close(self) -> None:
        if self.started_here and self.ray.is_initialized():
            self.ray.shutdown()


def _answers(address: str, timeout: float = 5.0) -> bool:
    """Whether something accepts a TCP connection at ``host:port`` (Ray's own connect waits minutes)."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout):
            return True
    except (OSError, ValueError):
        return False


def make_executor(name: str = "inprocess", address: str | None = None, workers: int | None = None):
    """The executor ``name`` (:data:`EXECUTORS`); falls back to in-process, saying so, when Ray is
    missing or its cluster does not answer."""
    from ..errors import SatSplatError

    if name not in EXECUTORS:
        raise SatSplatError(f"unknown executor {name!r}; choose one of {', '.join(EXECUTORS)}")
    if workers is not None and workers < 1:
        raise SatSplatError(f"--workers must be at least 1 (got {workers})")
    if name == "inprocess":
        return InProcess()
    try:
        import ray
    except ImportError:
        _say("--executor ray needs Ray (pip install 'satsplat[cluster]'); rendering in process instead")
        return InProcess()
    if ray.is_initialized():
        return RayExecutor(ray, started_here=False)
    if address and address != "auto" and not _answers(address):
        _say(f"the Ray cluster at {address} does not answer; rendering in process instead")
        return InProcess()
    try:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            path = os.pathsep.join(p for p in (_PACKAGE_ROOT, os.environ.get("PYTHONPATH")) if p)
            ray.init(num_cpus=workers or os.cpu_count(), include_dashboard=False, log_to_driver=False,
                     runtime_env={"env_vars": {"PYTHONPATH": path}})
    except Exception as exc:  # ConnectionError, TimeoutError, a cluster of another version, ...
        where = f"the Ray cluster at {address}" if address else "a local Ray instance"
        _say(f"cannot reach {where} ({type(exc).__name__}: {str(exc).splitlines()[0][:200]}); "
             "rendering in process instead")
        return InProcess()
    return RayExecutor(ray, started_here=True)
