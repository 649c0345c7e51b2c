"""The executor seam: where independent work items (Monte Carlo units, benchmark runs,
evaluation cells, training trials) are computed.

Every parallel driver of the library takes ``executor=`` and hands its items to
:func:`ordered_map`, which yields the results **in item order**, whatever ran them and
however many workers there were. Each item carries everything that fixes its numbers
(its seed, its chunk or run index), and the driver merges the results in that fixed
order, so a result never depends on the executor: local, a thread or process pool, one
Ray worker or a hundred give bitwise the same numbers.

Accepted executors (:func:`resolve`):

- ``"local"`` or ``None`` (default): in this process, one item after the other;
- any :class:`concurrent.futures.Executor` (a ``ThreadPoolExecutor``, a
  ``ProcessPoolExecutor``): items submitted to it, at most ``window`` in flight;
- a :class:`RayExecutor`, or the strings ``"ray"`` (a local Ray instance, or the one this
  process is already connected to), ``"ray:auto"`` / ``"auto"`` (an existing cluster found
  on this machine), ``"ray://HOST:PORT"`` (Ray Client) and ``"ray:HOST:PORT"`` (a
  cluster's GCS address). Ray is an optional extra: ``pip install auv_gym[ray]``.

Faults (Ray): a task whose worker dies is retried (``max_retries``, default 3); since
the task is a pure function of its item, the retry returns the same result and the merged
numbers are unchanged. An address that cannot be reached raises
:class:`ExecutorError` naming it, before any work. Ctrl-C cancels the tasks in flight;
nothing is written by this module.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import contextlib
import os
import socket
from collections.abc import Callable, Iterable, Iterator
from typing import Any

#: Seconds to wait for a TCP connection when probing a cluster's address.
PROBE_TIMEOUT_S = 5.0


class ExecutorError(ValueError):
    """An executor that cannot be used (Ray missing, an address that cannot be reached, a
    spelling that means nothing); the message names it. The command line prints it as one
    line with exit status 2."""


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ExecutorError("executor: Ray is not installed (pip install 'auv_gym[ray]')"
                            ) from None
    return ray


def _probe(address: str) -> None:
    """Refuse an address whose host:port accepts no TCP connection (Ray itself retries
    for a minute or more before giving up)."""
    hostport = address.split("://", 1)[-1].rsplit("/", 1)[0]
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise ExecutorError(f"--ray: {address!r} is not an address: use ray://HOST:PORT, "
                            "HOST:PORT, auto, or nothing for a local Ray instance")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), PROBE_TIMEOUT_S):
            pass
    except OSError as e:
        raise ExecutorError(f"--ray: cannot reach the Ray cluster at {address} "
                            f"({e.strerror or e})") from None


class RayExecutor:
    """Ray tasks, one per item, ``cpus_per_task`` CPUs each.

    Args:
        address: None (connect to the Ray instance this process already runs, or start a
            local one), ``"auto"`` (an existing cluster on this machine), ``"ray://H:P"``
            (Ray Client) or ``"H:P"`` (a cluster's GCS address).
        num_cpus: CPUs of a *local* instance started here (default: all of this machine).
        max_retries: times a task whose worker died is run again (identical result).
        cpus_per_task: CPUs each task reserves; numba in the task uses that many threads.
        max_workers: at most this many tasks in flight (default: as many as fit).
        ship_code: send this ``auv_gym`` package to the cluster's workers (Ray's
            ``runtime_env={"py_modules": ...}``) when connecting to a cluster by address,
            so the cluster needs only the dependencies, not this checkout.

    The connection is made on first use (:meth:`start`); a process already connected to
    Ray (``ray.init`` called before) uses that connection. :meth:`close` disconnects only
    if this object connected.
    """

    def __init__(self, address: str | None = None, *, num_cpus: int | None = None,
                 max_retries: int = 3, cpus_per_task: float = 1.0,
                 ship_code: bool = True, max_workers: int | None = None) -> None:
        if address is not None and not isinstance(address, str):
            raise ExecutorError(f"executor: a Ray address is a string, got {address!r}")
        if int(max_retries) != max_retries or max_retries < 0:
            raise ExecutorError(f"max_retries must be an integer >= 0, got {max_retries!r}")
        if not cpus_per_task > 0:
            raise ExecutorError(f"cpus_per_task must be > 0, got {cpus_per_task!r}")
        self.address = address or None
        self.num_cpus = num_cpus
        self.max_retries = int(max_retries)
        self.cpus_per_task = float(cpus_per_task)
        self.ship_code = ship_code
        if max_workers is not None and (int(max_workers) != max_workers or max_workers < 1):
            raise ExecutorError(f"max_workers must be an integer >= 1, got {max_workers!r}")
        self.max_workers = None if max_workers is None else int(max_workers)
        self._owned = False
        self._remote: dict[int, Any] = {}

    def __repr__(self) -> str:
        return f"RayExecutor({self.address or 'local'!s})"

    @property
    def workers(self) -> int:
        """Tasks that can run at once (the cluster's CPUs / cpus_per_task)."""
        ray = self.start()
        fit = max(1, int(ray.cluster_resources().get("CPU", 1) // self.cpus_per_task))
        return fit if self.max_workers is None else min(fit, self.max_workers)

    def start(self) -> Any:
        """Connect (or start a local instance); returns the ``ray`` module."""
        ray = _ray()
        if self.address not in (None, "auto"):
            _probe(self.address)
        if ray.is_initialized():  # this process is connected already: use that
            return ray
        kwargs: dict[str, Any] = {"log_to_driver": False, "configure_logging": False}
        if self.address is None:
            kwargs.update(num_cpus=self.num_cpus, include_dashboard=False)
        else:
            if self.address.startswith("ray://"):
                kwargs = {}  # Ray Client: the driver-side options do not apply
            if self.ship_code:  # the package's folder (a module object does not pickle
                # through Ray Client)
                kwargs["runtime_env"] = {"py_modules": [os.path.dirname(__file__)]}
        try:
            # "local": a new instance even where a `ray start` left its address behind
            ray.init(address=self.address or "local", **kwargs)
        except Exception as e:  # Ray raises plain Exception too (a local node that
            # timed out during startup on a loaded machine): one line, not a traceback
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            with contextlib.suppress(Exception):  # stop what a half-started node left
                ray.shutdown()
            where = self.address or "a local instance"
            raise ExecutorError(f"--ray: cannot connect to Ray at {where}: {first}"
                                ) from None
        self._owned = True
        return ray

    def close(self) -> None:
        """Disconnect if this object connected (a session it joined stays up)."""
        if self._owned:
            ray = _ray()
            if ray.is_initialized():
                ray.shutdown()
            self._owned = False

    def _task(self, ray: Any) -> Any:
        key = id(ray)
        if key not in self._remote:
            self._remote[key] = ray.remote(_ray_call).options(
                num_cpus=self.cpus_per_task, max_retries=self.max_retries,
                retry_exceptions=False)
        return self._remote[key]

    def imap(self, fn: Callable[[Any, Any], Any], items: Iterable[Any], shared: Any,
             window: int) -> Iterator[Any]:
        ray = self.start()
        task = self._task(ray)
        _by_value_if_not_importable(ray, fn)
        if self.max_workers is not None:
            window = min(window, self.max_workers)
        ref = ray.put(shared)
        threads = max(1, int(self.cpus_per_task))
        pending: collections.deque[Any] = collections.deque()
        it = iter(items)
        try:
            for item in it:
                pending.append(task.remote(fn, ref, item, threads))
                if len(pending) >= window:
                    yield ray.get(pending.popleft())
            while pending:
                yield ray.get(pending.popleft())
        finally:
            for r in pending:  # Ctrl-C or an error: stop what is still queued
                with contextlib.suppress(Exception):  # best effort on the way out
                    ray.cancel(r, force=True)


def _by_value_if_not_importable(ray: Any, fn: Callable[..., Any]) -> None:
    """Ship ``fn``'s module by value when workers could not import it by name: a script
    loaded from its path (e.g. ``scripts/suite_table.py`` imported by a test or another
    script) is on no ``sys.path`` entry. ``__main__`` is shipped by value by Ray already."""
    import importlib.machinery
    import sys

    name = getattr(fn, "__module__", None) or "__main__"
    mod = sys.modules.get(name)
    if name == "__main__" or mod is None or name.partition(".")[0] == "auv_gym":
        return  # (auv_gym itself: installed, or shipped with runtime_env)
    if importlib.machinery.PathFinder.find_spec(name.partition(".")[0], sys.path) is None:
        ray.cloudpickle.register_pickle_by_value(mod)


def _ray_call(fn: Callable[[Any, Any], Any], shared: Any, item: Any, threads: int) -> Any:
    """A Ray task: ``fn(shared, item)`` with numba limited to the task's CPUs."""
    os.environ.setdefault("NUMBA_NUM_THREADS", str(threads))
    try:
        import numba

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    except ImportError:  # pragma: no cover - numba is a core dependency
        pass
    return fn(shared, item)


class _Local:
    workers = 1

    def __repr__(self) -> str:
        return "local"

    def imap(self, fn: Callable[[Any, Any], Any], items: Iterable[Any], shared: Any,
             window: int) -> Iterator[Any]:
        for item in items:
            yield fn(shared, item)

    def close(self) -> None:
        pass


class _Futures:
    def __init__(self, pool: cf.Executor) -> None:
        ctx = getattr(pool, "_mp_context", None)
        if isinstance(pool, cf.ProcessPoolExecutor) and ctx is not None and \
                ctx.get_start_method() == "fork":
            raise ExecutorError(
                "executor: a ProcessPoolExecutor that forks would crash numba's OpenMP "
                "threads (fork() after OpenMP is unsafe); create it with mp_context="
                "multiprocessing.get_context('spawn') or 'forkserver'")
        self.pool = pool
        self.workers = int(getattr(pool, "_max_workers", 1) or 1)

    def __repr__(self) -> str:
        return repr(self.pool)

    def imap(self, fn: Callable[[Any, Any], Any], items: Iterable[Any], shared: Any,
             window: int) -> Iterator[Any]:
        pending: collections.deque[cf.Future[Any]] = collections.deque()
        try:
            for item in items:
                pending.append(self.pool.submit(fn, shared, item))
                if len(pending) >= window:
                    yield pending.popleft().result()
            while pending:
                yield pending.popleft().result()
        finally:
            for f in pending:
                f.cancel()

    def close(self) -> None:
        pass  # the caller's pool: the caller shuts it down


LOCAL = _Local()


def resolve(executor: object) -> Any:
    """The runner behind an ``executor=`` argument (see the module docstring).

    Raises:
        ExecutorError: an unknown spelling, or Ray asked for but not installed.
    """
    if executor is None or executor == "local":
        return LOCAL
    if isinstance(executor, (RayExecutor, _Local, _Futures)):
        return executor
    if isinstance(executor, cf.Executor):
        return _Futures(executor)
    if isinstance(executor, str):
        if executor == "ray":
            _ray()
            return RayExecutor()
        if executor.startswith("ray://"):
            _ray()
            return RayExecutor(executor)
        if executor.startswith("ray:") or executor == "auto":
            _ray()
            return RayExecutor(executor.removeprefix("ray:") or None)
    raise ExecutorError(
        "executor must be 'local', a concurrent.futures.Executor, a RayExecutor, 'ray', "
        f"'ray:auto', 'ray://HOST:PORT' or 'ray:HOST:PORT', got {executor!r}")


def ray_executor_from_option(value: str | None) -> Any:
    """The executor of a ``--ray [ADDRESS]`` option: None (option absent) is local;
    ``""`` (no address) a local Ray instance; otherwise the address."""
    if value is None:
        return LOCAL
    if value == "":
        return resolve("ray")
    if value.startswith("ray://") or value == "auto":
        return resolve(value)
    return resolve(f"ray:{value}")


def ordered_map(executor: object, fn: Callable[[Any, Any], Any], items: Iterable[Any],
                shared: Any = None, window: int | None = None) -> Iterator[Any]:
    """``fn(shared, item)`` for each item, yielded in item order.

    ``fn`` must be a module-level function (pickled for processes and Ray) and a pure
    function of its arguments, so that where it runs does not change the result.
    ``shared`` is sent once per worker (Ray: one object in the store), not per item.
    At most ``window`` items are in flight (default 4 per worker), which bounds the
    results held while an early item is still running.
    """
    runner = resolve(executor)
    if window is None:
        window = 4 * max(1, runner.workers)
    return runner.imap(fn, items, shared, max(1, int(window)))


def add_ray_option(parser: Any, what: str) -> None:
    """The ``--ray [ADDRESS]`` option of a command (``what`` says what runs on Ray)."""
    parser.add_argument(
        "--ray", nargs="?", const="", default=None, metavar="ADDRESS",
        help=f"run {what} as Ray tasks (needs the ray extra): no ADDRESS starts a local "
             "Ray instance, 'auto' joins the cluster running on this machine, "
             "ray://HOST:PORT connects through Ray Client, HOST:PORT to a cluster's head; "
             "results are bitwise those of the local run")
