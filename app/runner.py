"""Independent units of simulated work (a collection shard, an object's grasps, an evaluation unit) on
workers: in this process (one worker), on local processes (``--jobs N``), or as Ray tasks on a cluster
(``--ray ADDRESS``, docs/cluster.md).

Every unit is a pure function of its arguments (its own seed, a fresh simulated robot), and
:func:`run_units` returns the results in the order of the units, so the results do not depend on the
number of workers, nor on where they ran.

On Ray, the project's code travels to the workers through Ray's runtime environment (``py_modules``: a
copy of the ``gws`` package without virtual environment, caches, docs, tests and records), and the
arguments (the loaded :class:`~gws.app.config.Config` among them) travel as task arguments, so a node
needs only the project's dependencies installed, not the project nor its config files. Data files named
by an absolute path (an object set or a checkpoint outside the package) must exist at that path on every
node.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import shutil
import socket
import tempfile
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

PROBE_TIMEOUT_S = 5.0
"""How long the Ray head's port may take to accept a connection before ``--ray ADDRESS`` is refused."""

SHIPPED_EXCLUDES = (".venv", ".git", ".mypy_cache", ".hypothesis", ".pytest_cache", ".ruff_cache", "__pycache__",
                    "runs", "docs", "tests", "build", "dist", "*.egg-info", "*.h5", "*.part", "*.pyc")
"""What the runtime environment leaves out of the ``gws`` package copy sent to the workers."""


class RunnerError(Exception):
    """The workers could not be started or reached (a one-line message for the command line)."""


class WorkerLost(RunnerError):
    """A worker died mid-unit; the units finished before and after it were delivered."""


@dataclass(frozen=True)
class Runner:
    """Where units run: ``jobs`` local processes (1: this process), or the Ray cluster at ``ray_address``."""

    jobs: int = 1
    ray_address: str | None = None

    @property
    def label(self) -> str:
        if self.ray_address is not None:
            return f"Ray at {self.ray_address}"
        return f"{self.jobs} {'worker' if self.jobs == 1 else 'workers'}"


def default_jobs() -> int:
    """One per core this process may use."""
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def run_units(fn: Callable[..., Any], calls: Sequence[tuple[Any, ...]], runner: Runner,
              on_result: Callable[[int, Any], None] | None = None,
              initializer: Callable[..., None] | None = None, initargs: tuple[Any, ...] = (),
              *, on_tick: Callable[[], None] | None = None, isolate: bool = False) -> list[Any]:
    """``[fn(*args) for args in calls]``, on the runner's workers. ``on_result(i, result)`` as unit ``i``
    finishes (in the driver, in the order they finish). ``fn`` must be importable by name (a module-level
    function). ``initializer(*initargs)`` runs once per local worker process (not on Ray). ``on_tick()``
    runs in the driver every 0.2 s while local workers run and once after the last unit (e.g. to drain a
    progress queue the workers fill). ``isolate``: local units run in worker processes even for one worker
    or one unit, so a unit that crashes its process never takes the driver with it.

    A unit that raises stops the run with that exception. A worker that dies (killed, out of memory)
    raises :class:`WorkerLost` once every other unit has run, so what could finish was delivered."""
    results: list[Any] = [None] * len(calls)

    def deliver(i: int, result: Any) -> None:
        results[i] = result
        if on_result is not None:
            on_result(i, result)

    if runner.ray_address is not None:
        _run_ray(fn, calls, runner.ray_address, deliver)
    elif (runner.jobs <= 1 or len(calls) <= 1) and not isolate:
        if initializer is not None:
            initializer(*initargs)
        for i, args in enumerate(calls):
            deliver(i, fn(*args))
            if on_tick is not None:
                on_tick()
    elif calls:
        _run_local(fn, calls, max(1, min(runner.jobs, len(calls))), deliver, initializer, initargs, on_tick)
    return results


def _run_local(fn: Callable[..., Any], calls: Sequence[tuple[Any, ...]], jobs: int,
               deliver: Callable[[int, Any], None], initializer: Callable[..., None] | None,
               initargs: tuple[Any, ...], on_tick: Callable[[], None] | None) -> None:
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=initializer, initargs=initargs) as pool:
        futures = {pool.submit(fn, *args): i for i, args in enumerate(calls)}
        pending = set(futures)
        try:
            while pending:
                done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                if on_tick is not None:
                    on_tick()
                for fut in done:
                    deliver(futures[fut], fut.result())
        except BrokenProcessPool as e:
            raise WorkerLost(f"a worker process died ({e})") from e
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise
    if on_tick is not None:
        on_tick()


# --- Ray --------------------------------------------------------------------------------------------------
def _host_port(address: str) -> tuple[str, int] | None:
    """(host, port) of ``HOST:PORT`` or ``ray://HOST:PORT``; None for ``auto`` / ``local``; RunnerError else."""
    if address in ("auto", "local"):
        return None
    rest = address.removeprefix("ray://")
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise RunnerError(f"--ray {address}: expected HOST:PORT of the Ray head (as `ray start --head` printed it) "
                          "or 'auto'")
    return host.strip("[]"), int(port)


def probe(address: str, timeout_s: float = PROBE_TIMEOUT_S) -> None:
    """RunnerError (one line) unless something accepts connections at ``address`` within ``timeout_s``:
    ``ray.init`` on a wrong address retries for minutes before it gives up."""
    hp = _host_port(address)
    if hp is None:
        return
    host, port = hp
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except socket.gaierror as e:
        raise RunnerError(f"--ray {address}: unknown host {host} ({e.strerror})") from None
    except OSError as e:
        why = "timed out" if isinstance(e, TimeoutError) else (e.strerror or type(e).__name__).lower()
        raise RunnerError(f"--ray {address}: no Ray head answers at {host}:{port} ({why}); start one there with "
                          f"`ray start --head --port {port}`, or give the address it printed") from None


def _ignore(folder: str, names: list[str]) -> set[str]:
    import fnmatch

    return {n for n in names for pattern in SHIPPED_EXCLUDES if fnmatch.fnmatch(n, pattern)}


@contextmanager
def shipped_package() -> Iterator[Path]:
    """A copy of the ``gws`` package (as a folder named ``gws``, whatever the checkout's folder is called)
    without :data:`SHIPPED_EXCLUDES`: what the runtime environment's ``py_modules`` uploads."""
    import gws

    src = Path(gws.__file__).resolve().parent
    with tempfile.TemporaryDirectory(prefix="gws-ray-") as tmp:
        dst = Path(tmp) / "gws"
        shutil.copytree(src, dst, ignore=_ignore, symlinks=False)
        yield dst


@contextmanager
def ray_session(address: str) -> Iterator[Any]:
    """``ray`` connected to the cluster at ``address`` with the project in its runtime environment;
    RunnerError (one line) for a missing ray, a wrong address or a missing / wrong token. Nested sessions
    share the outer one's connection."""
    try:
        import ray
        from ray.exceptions import AuthenticationError
    except ImportError:
        raise RunnerError("--ray needs the optional dependency: pip install 'gws[cluster]'") from None
    if ray.is_initialized():  # inside an outer ray_session: that one connected and will disconnect
        yield ray
        return
    probe(address)
    with shipped_package() as package:
        try:
            ray.init(address=address, runtime_env={"py_modules": [str(package)]}, log_to_driver=False,
                     logging_level=logging.WARNING, ignore_reinit_error=True, configure_logging=False)
        except AuthenticationError:
            raise RunnerError(f"--ray {address}: the cluster asks for an authentication token and this machine has "
                              "none, or another: copy the head's token (`ray get-auth-token` there) to "
                              "~/.ray/auth_token here, or point RAY_AUTH_TOKEN_PATH at it") from None
        except ConnectionError as e:
            raise RunnerError(f"--ray {address}: {str(e).splitlines()[0] if str(e) else type(e).__name__}") from None
        try:
            yield ray
        finally:
            ray.shutdown()


def _run_ray(fn: Callable[..., Any], calls: Sequence[tuple[Any, ...]], address: str,
             deliver: Callable[[int, Any], None]) -> None:
    """Each unit a Ray task of one CPU, not retried: a lost worker is reported like a local one (the
    command stops with one line once the other units are done, and a re-run continues)."""
    with ray_session(address) as ray:
        from ray.exceptions import RayTaskError, WorkerCrashedError

        task = ray.remote(num_cpus=1, max_retries=0)(fn)
        refs = {task.remote(*args): i for i, args in enumerate(calls)}
        pending, lost = list(refs), []
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    try:
                        result = ray.get(ref)
                    except RayTaskError as e:  # what the unit raised, as that exception
                        cause = getattr(e, "cause", None)
                        raise (cause if isinstance(cause, BaseException) else e) from None
                    except (WorkerCrashedError, ray.exceptions.NodeDiedError,
                            ray.exceptions.LocalRayletDiedError) as e:
                        lost.append(f"unit {refs[ref]}: {type(e).__name__}")
                        continue
                    deliver(refs[ref], result)
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        if lost:
            raise WorkerLost(f"{len(lost)} Ray {'worker' if len(lost) == 1 else 'workers'} died "
                             f"({', '.join(lost)})")
