"""Executors behind the `concurrent.futures.Executor` interface: a local one (default) and Ray (clusters).

`LocalExecutor` runs every call in a fresh process (spawn start method) with at most ``workers`` at once, so a run
that crashes the interpreter or is killed by the OS (the OOM killer, SIGKILL) fails alone: its future raises
`WorkerDied` and the other runs go on. A shared process pool cannot promise that (one dead worker breaks the whole
`ProcessPoolExecutor`). `RayExecutor` submits the same calls as Ray tasks, to a local Ray instance on loopback or
to a running cluster (``address``).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal


class WorkerDied(RuntimeError):
    """The process running a call ended without returning (killed by a signal, or crashed)."""


class RemoteError(RuntimeError):
    """The call raised in its worker; the message is the remote exception's type and text."""


def _child(conn, fn, args, kwargs) -> None:
    try:
        result = (True, fn(*args, **kwargs))
    except BaseException as e:  # everything must reach the parent, as text
        result = (False, f"{type(e).__name__}: {e}")
    conn.send(result)
    conn.close()


def _exit_reason(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with code {code}"


class LocalExecutor(cf.Executor):
    """One fresh spawned process per call, ``workers`` at a time (default: the number of cores)."""

    def __init__(self, workers: int | None = None):
        """Create the executor; ``workers`` must be >= 1."""
        workers = workers or os.cpu_count() or 1
        if workers < 1:
            raise ValueError(f"workers={workers} must be >= 1")
        self.workers = workers
        self._ctx = multiprocessing.get_context("spawn")
        self._slots = cf.ThreadPoolExecutor(max_workers=workers, thread_name_prefix="rcpo-worker")

    def submit(self, fn, /, *args, **kwargs) -> cf.Future:
        """Run ``fn(*args, **kwargs)`` in its own process; ``fn`` must be importable (picklable)."""
        return self._slots.submit(self._run_in_process, fn, args, kwargs)

    def _run_in_process(self, fn, args, kwargs):
        receive, send = self._ctx.Pipe(duplex=False)
        process = self._ctx.Process(target=_child, args=(send, fn, args, kwargs), daemon=True)
        process.start()
        send.close()  # so that recv() sees EOF when the child dies
        try:
            ok, value = receive.recv()
        except EOFError:
            process.join()
            raise WorkerDied(f"worker process {_exit_reason(process.exitcode)}") from None
        finally:
            receive.close()
        process.join()
        if not ok:
            raise RemoteError(value)
        return value

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Stop accepting calls; with ``wait``, block until the running ones end."""
        self._slots.shutdown(wait=wait, cancel_futures=cancel_futures)


class RayExecutor(cf.Executor):
    """Ray tasks (one CPU each). Without ``address`` it starts a local Ray instance on loopback."""

    def __init__(self, address: str | None = None, workers: int | None = None):
        """Connect to (or start) Ray.

        Raises:
            ImportError: when Ray is not installed (``pip install rcpo-bench[ray]``).
        """
        try:
            import ray
        except ImportError:
            raise ImportError("the ray executor needs Ray: pip install 'rcpo-bench[ray]'") from None
        self._ray = ray
        if not ray.is_initialized():
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(
                    num_cpus=workers or os.cpu_count(),
                    include_dashboard=False,
                    log_to_driver=False,
                    _node_ip_address="127.0.0.1",
                )
        self._remote = ray.remote(num_cpus=1, max_retries=0)(_ray_call)

    def submit(self, fn, /, *args, **kwargs) -> cf.Future:
        """Run ``fn(*args, **kwargs)`` as a Ray task; a crashed worker surfaces as `WorkerDied`."""
        outer: cf.Future = cf.Future()
        inner = self._remote.remote(fn, args, kwargs).future()

        def relay(f: cf.Future) -> None:
            try:
                outer.set_result(f.result())
            except self._ray.exceptions.RayTaskError as e:
                outer.set_exception(RemoteError(str(e.cause) if e.cause else str(e)))
            except (self._ray.exceptions.WorkerCrashedError, self._ray.exceptions.NodeDiedError) as e:
                outer.set_exception(WorkerDied(f"Ray worker died: {type(e).__name__}"))
            except BaseException as e:
                outer.set_exception(e)

        inner.add_done_callback(relay)
        return outer

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Disconnect from Ray (a local instance is stopped)."""
        self._ray.shutdown()


def _ray_call(fn, args, kwargs):
    return fn(*args, **kwargs)


def make_executor(kind: str, workers: int | None = None, address: str | None = None) -> cf.Executor:
    """``local`` (default) or ``ray``.

    Raises:
        ValueError: for an unknown kind.
    """
    if kind == "local":
        return LocalExecutor(workers)
    if kind == "ray":
        return RayExecutor(address, workers)
    raise ValueError(f"unknown executor {kind!r} (known: local, ray)")
