"""The Ray backend of ``lndf eval`` and ``lndf dataset generate`` (``--backend ray``).

The one module that imports ``ray`` (the optional extra ``lndf-studio[cluster]``), and only when
a ``RayBackend`` is entered: the local process pool needs no Ray.

A job is a sequence of calls ``fn(shared, arg)``. ``shared`` (a column's demos, checkpoint bytes
and how to build its transferer) goes into the object store once (``share``) and is fetched once
per worker process; each ``arg`` (a trial spec, an attempt index) is one Ray task on one CPU.
Results stream back in the order they finish (``map``); only the driver writes files. A worker
that dies mid-task is retried up to ``max_retries`` times; a task that still cannot finish comes
back as a ``Failure`` with its reason, so the run goes on.
"""

from __future__ import annotations

import logging
import os
import re
import socket
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from lndf import _cpu
from lndf.errors import LndfError, ParameterError

__all__ = ["INSTALL_HINT", "Failure", "RayBackend", "Shared", "TaskSetupError", "check_address"]

INSTALL_HINT = "pip install 'lndf-studio[cluster]' (or bash scripts/setup.sh)"

_ADDRESS = re.compile(r"^(auto|(ray://)?[A-Za-z0-9._\-]+:\d{1,5})$")

TORCH_THREADS = 1
"""torch threads in a task (the local pool's ``WORKER_TORCH_THREADS``); part of the code path."""


WINDOW_REFRESH_S = 10.0
"""How often ``RayBackend.map`` reads the cluster's CPUs again (an autoscaled cluster grows)."""


class TaskSetupError(LndfError):
    """A worker cannot run a job's tasks at all (it cannot build the transferer, it lacks lndf,
    it runs another CPU code path): the run stops with this message instead of recording it as
    every trial's outcome."""


@dataclass(frozen=True)
class Failure:
    """A task that did not return a result: its worker died more than ``max_retries`` times, or
    the task raised outside the trial's own guard."""

    reason: str


@dataclass(frozen=True)
class Shared:
    """A value in the object store, as a task argument. The reference sits in a tuple so that Ray
    hands it over unresolved: a worker fetches the value on its first task only."""

    box: tuple


def check_address(address: str | None) -> None:
    """Refuse an ``--address`` that is none of the forms Ray connects to."""
    if address is not None and not _ADDRESS.match(address):
        raise ParameterError(f"--address {address!r}: give auto (the cluster `ray start` runs on this machine), "
                             "HOST:PORT (the head node's GCS port, 6379 by default) or ray://HOST:PORT "
                             "(Ray Client, 10001 by default)")


def _probe(address: str, timeout_s: float = 5.0) -> None:
    """Refuse within ``timeout_s`` a HOST:PORT where nothing listens (Ray itself retries for minutes)."""
    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ParameterError(f"--address {address}: nothing answers there ({exc.strerror or exc}); start the head "
                             "node with `ray start --head` and check HOST:PORT") from None


def _import_ray():
    try:
        # optional extra: Ray (lndf-studio[cluster]) loads only for --backend ray
        import ray
    except ImportError:
        raise ParameterError(f"--backend ray needs Ray, which is not installed here: {INSTALL_HINT}") from None
    return ray


def _pin_env() -> dict[str, str]:
    """The CPU code-path variables in effect here, for the workers of a cluster this process did
    not start (a local Ray started here inherits them anyway)."""
    names = (_cpu.PIN_ENV, *_cpu._pins("avx2"))
    return {name: os.environ[name] for name in names if name in os.environ}


_SHARED: dict[str, Any] = {}
"""A worker process's shared values, by object id: fetched on the first task that needs them."""


def _run(fn: Callable[[Any, Any], Any], box: tuple, arg: Any) -> Any:
    """The one Ray task: ``fn(shared value, arg)`` in a worker."""
    ref, code_path = box
    key = ref.hex()
    if key not in _SHARED:
        # optional extra: Ray (lndf-studio[cluster]) loads only for --backend ray
        import ray

        if code_path is not None and (here := _cpu.code_path(TORCH_THREADS)) != code_path:
            raise TaskSetupError(f"a Ray worker on {ray.util.get_node_ip_address()} runs CPU code path "
                                 f"[{_cpu.describe(here)}], the driver [{_cpu.describe(code_path)}]; give every "
                                 f"node the same {_cpu.PIN_ENV} (docs/cluster.md)")
        _SHARED[key] = ray.get(ref)
    return fn(_SHARED[key], arg)


class RayBackend:
    """Where tasks run: the Ray cluster at ``address`` ("auto", "HOST:PORT", "ray://HOST:PORT"),
    or, without one, a local Ray started here with ``num_cpus`` CPUs (default: the machine's).
    Inside a process that already called ``ray.init`` (a notebook, the tests), that Ray is
    used and left running. A context manager: ``with RayBackend() as backend: ...``."""

    def __init__(self, address: str | None = None, num_cpus: int | None = None, max_retries: int = 3,
                 in_flight: int | None = None):
        check_address(address)
        if max_retries < 0:
            raise ParameterError(f"max_retries must be >= 0, got {max_retries}")
        self.address, self.num_cpus, self.max_retries, self.in_flight = address, num_cpus, max_retries, in_flight
        self._ray: Any = None
        self._owner = False
        self._code_path: dict | None = None

    def __enter__(self) -> RayBackend:
        ray = _import_ray()
        if self.address not in (None, "auto"):
            _probe(self.address)
        if not ray.is_initialized():
            where = "a local Ray" if self.address is None else f"--address {self.address}"
            try:
                ray.init(address=self.address, num_cpus=self.num_cpus if self.address is None else None,
                         include_dashboard=False if self.address is None else None, log_to_driver=False,
                         logging_level=logging.WARNING, runtime_env={"env_vars": _pin_env()})
            except Exception as exc:  # ray raises ConnectionError, RuntimeError, ValueError, grpc errors ...
                reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0].split(". ")[0]
                hint = ("start one with `ray start --head`" if self.address is not None
                        else "see /tmp/ray/session_latest/logs")
                raise ParameterError(f"{where}: cannot start or reach a Ray cluster ({reason[:200]}); {hint}") from None
            self._owner = True
        self._ray = ray
        self._code_path = _cpu.code_path(TORCH_THREADS)
        return self

    def __exit__(self, *exc) -> None:
        if self._owner:
            self._ray.shutdown()
        self._ray, self._owner = None, False

    @property
    def cpus(self) -> int:
        """CPUs the cluster has now (a task takes one)."""
        return max(1, int(self._ray.cluster_resources().get("CPU", 1)))

    def share(self, value: Any) -> Shared:
        """Put ``value`` into the object store once."""
        return Shared((self._ray.put(value), self._code_path))

    def map(self, fn: Callable[[Any, Any], Any], calls: Iterable[tuple[Shared, Any]]) -> Iterator[tuple[int, Any]]:
        """Run ``fn(shared, arg)`` for each ``(shared, arg)`` of ``calls`` as a Ray task; yield
        ``(index in calls, result or Failure)`` as tasks finish. At most ``in_flight`` tasks (default:
        twice the cluster's CPUs, read again every ``WINDOW_REFRESH_S`` as nodes join or leave)
        are out at once, taken from ``calls`` in order, so a lazy ``calls`` is read only as far as
        it is run; closing the iterator cancels the rest."""
        ray = self._ray
        if ray is None:
            raise RuntimeError("RayBackend.map outside `with RayBackend() as backend:`")
        task = ray.remote(_run).options(num_cpus=1, max_retries=self.max_retries, retry_exceptions=False)
        window, sized = self.in_flight or 2 * self.cpus, time.monotonic()
        source = iter(enumerate(calls))
        pending: dict[Any, int] = {}
        try:
            while True:
                if self.in_flight is None and time.monotonic() - sized > WINDOW_REFRESH_S:
                    window, sized = 2 * self.cpus, time.monotonic()
                for i, (shared, arg) in source:
                    pending[task.remote(fn, shared.box, arg)] = i
                    if len(pending) >= window:
                        break
                if not pending:
                    return
                [ref], _ = ray.wait(list(pending), num_returns=1)
                i = pending.pop(ref)
                yield i, self._result(ref)
        finally:
            for ref in pending:
                try:
                    ray.cancel(ref)
                except Exception:  # already finished or gone with its worker
                    pass

    def _result(self, ref) -> Any:
        ray = self._ray
        try:
            return ray.get(ref)
        except ray.exceptions.RayTaskError as exc:
            cause = getattr(exc, "cause", None)
            if isinstance(cause, TaskSetupError):
                raise TaskSetupError(str(cause)) from None
            text = str(exc)
            if "No module named 'lndf'" in text:
                raise TaskSetupError(f"the Ray workers cannot import lndf: install lndf-studio on every node "
                                     f"({INSTALL_HINT}; docs/cluster.md)") from None
            what = f"{type(cause).__name__}: {cause}" if cause is not None else text.strip().splitlines()[-1]
            return Failure(what)
        except ray.exceptions.RayError as exc:  # the worker or its node died on every try
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            return Failure(f"{type(exc).__name__} after {self.max_retries + 1} tries: {first[:300]}")
