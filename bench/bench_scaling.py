"""Benchmark of collection scaling: local worker processes against a local Ray head (``python bench/bench_scaling.py``).

Writes a small collection plan (24 interactions in 10 shards: the lego brick and the jenga block, 4
episodes of 2 interactions each; the plush roll, 2 episodes of 4) to a temporary folder and collects it
with ``gws-collect``, each run a subprocess from an empty output folder:

1. ``--workers 1``;
2. ``--workers 2``;
3. ``--ray`` on a Ray head of 2 CPUs that the benchmark starts itself on 127.0.0.1 (a free port, its own
   token through ``RAY_AUTH_TOKEN_PATH``, no dashboard), when ray is importable and ``--no-ray`` is not
   given. The head runs in its own process group, and only that group is killed at the end (never
   ``ray stop``, which would stop every Ray on the machine). Its start-up is not part of the run's wall.

Every 0.3 s it samples VmRSS (``/proc/PID/status``) of the worker processes (the descendants of the
``gws-collect`` process; with Ray, the ``ray::`` processes under the benchmark's own head) and of the
``gws-collect`` process itself (the driver). It prints one table: runner, interactions/s, wall s (process
start-up included), speed-up against 1 worker (measured in the same run), peak RSS per worker (the
highest; with Ray, also the highest of the workers that never ran a shard: ``idle``), driver RSS; then
checks that all the datasets have the same content digest and prints it (exit status 1 if not).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from _timing import rss_kib

from gws.app.config import load_config
from gws.data.dataset import content_digest
from gws.data.plan import make_plan

PLAN = """\
collect:
  set1: {only: [lego-brick, jenga-block], grasps: [4, 4], regrasps: [1, 1]}
  set2: {only: [plush-roll], grasps: [2, 2], regrasps: [3, 3]}
  shard_episodes: 1
"""
SEED = 7
SAMPLE_S = 0.3
RAY = Path(sys.executable).with_name("ray")
MIB = 1024  # VmRSS is in kB


def cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = []
        try:
            for task in Path(f"/proc/{p}/task").iterdir():
                kids += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
        out += kids
        todo += kids
    return out


@dataclass
class Run:
    runner: str
    wall_s: float
    driver_kb: int
    peak_kb: dict[int, int] = field(default_factory=dict)
    busy: set[int] = field(default_factory=set)
    """Workers seen running a shard (Ray names a busy worker ``ray::FUNCTION``, an idle one ``ray::IDLE``)."""


def timed_run(runner: str, cmd: list[str], env: dict[str, str], workers: Callable[[int], list[int]]) -> Run:
    """Runs ``cmd``, sampling the RSS of ``workers(pid)`` and of the process itself every 0.3 s."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    run = Run(runner, 0.0, 0)
    output: list[str] = []
    # the pipe is drained apart, so a chatty run cannot block on a full pipe
    reader = threading.Thread(target=lambda: output.extend(proc.stdout), daemon=True)  # type: ignore[arg-type]
    reader.start()
    while True:
        for p in workers(proc.pid):
            run.peak_kb[p] = max(run.peak_kb.get(p, 0), rss_kib(p))
            if cmdline(p).startswith(b"ray::collect_shard"):
                run.busy.add(p)
        run.driver_kb = max(run.driver_kb, rss_kib(proc.pid))
        try:
            proc.wait(timeout=SAMPLE_S)
            break
        except subprocess.TimeoutExpired:
            continue
    run.wall_s = time.perf_counter() - t0
    reader.join(timeout=10)
    run.peak_kb = {p: kb for p, kb in run.peak_kb.items() if kb > 0}
    if proc.returncode != 0:
        sys.exit(f"{runner}: gws-collect exited {proc.returncode}:\n{''.join(output)[-3000:]}")
    return run


def pool_workers(pid: int) -> list[int]:
    """The local pool's worker processes: the descendants of ``gws-collect`` but multiprocessing's tracker."""
    return [p for p in descendants(pid) if b"resource_tracker" not in cmdline(p)]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class RayHead:
    """A Ray head of 2 CPUs on 127.0.0.1 with its own token, in its own process group."""

    def __init__(self) -> None:
        self.base = Path(tempfile.mkdtemp(prefix="gwsray-", dir="/tmp"))  # short: Ray's unix sockets live under it
        token = self.base / "token"
        token.write_text(secrets.token_hex(32))
        token.chmod(0o600)
        port = free_port()
        self.address = f"127.0.0.1:{port}"
        self.env = {**os.environ, "RAY_AUTH_TOKEN_PATH": str(token), "RAY_USAGE_STATS_ENABLED": "0"}
        self.log_path = self.base / "head.log"
        self.log = self.log_path.open("w")
        start = [str(RAY), "start", "--head", "--block", f"--port={port}", "--node-ip-address=127.0.0.1",
                 "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats",
                 f"--temp-dir={self.base / 'ray'}"]
        self.proc = subprocess.Popen(start, env=self.env, stdout=self.log, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        deadline = time.monotonic() + 90
        while "Ray runtime started" not in self.log_path.read_text():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                text = self.log_path.read_text()[-3000:]
                self.stop()
                sys.exit(f"the Ray head did not start:\n{text}")
            time.sleep(0.2)

    def workers(self, _driver: int) -> list[int]:
        """This head's Ray workers under its own process tree: ``ray::IDLE`` or ``ray::FUNCTION`` (Ray's agents
        are ``ray::`` processes too, and a worker that has not named itself yet is a plain python)."""
        return [p for p in descendants(self.proc.pid) if cmdline(p).startswith((b"ray::IDLE", b"ray::collect_shard"))]

    def stop(self) -> None:
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)  # this head's group only
        except ProcessLookupError:
            pass
        self.proc.wait(timeout=30)
        self.log.close()
        shutil.rmtree(self.base, ignore_errors=True)


def collect_cmd(out: Path, overlay: Path, *runner: str) -> list[str]:
    return [sys.executable, "-m", "gws.app.collect", "--out", str(out), "--config", str(overlay),
            "--seed", str(SEED), "--plain", *runner]


def worker_rss(run: Run) -> str:
    if not run.peak_kb:
        return "-"
    ray = run.runner.startswith("Ray")
    busy = [kb for p, kb in run.peak_kb.items() if p in run.busy or not ray]
    idle = [kb for p, kb in run.peak_kb.items() if p not in run.busy and ray]
    text = f"{max(busy or [0]) // MIB} MiB"
    return text + (f" (idle {max(idle) // MIB} MiB)" if idle else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-ray", action="store_true", help="only the local worker processes")
    ap.add_argument("--keep", type=Path, metavar="DIR", help="collect the datasets in DIR (created) and keep them")
    args = ap.parse_args()
    use_ray = not args.no_ray and importlib.util.find_spec("ray") is not None and RAY.exists()
    with tempfile.TemporaryDirectory(prefix="gws-scaling-") as tmp:
        overlay = Path(tmp) / "scale.yaml"
        overlay.write_text(PLAN)
        root = args.keep if args.keep is not None else Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        plan = make_plan(load_config(overlay), SEED)
        n_int = sum(s.interactions for s in plan)
        print(f"plan: {n_int} interactions in {len(plan)} shards (seed {SEED}); {os.cpu_count()} cores, "
              f"load average {os.getloadavg()[0]:.1f}")
        runs, outs = [], []
        for workers in (1, 2):
            out = root / f"workers{workers}"
            if out.exists():
                sys.exit(f"{out} exists: the runs start from an empty folder")
            name = f"{workers} local worker{'s' if workers > 1 else ''}"
            runs.append(timed_run(name, collect_cmd(out, overlay, "--workers", str(workers)), dict(os.environ),
                                  pool_workers))
            outs.append(out)
        if use_ray:
            out = root / "ray"
            if out.exists():
                sys.exit(f"{out} exists: the runs start from an empty folder")
            head = RayHead()
            try:
                runs.append(timed_run("Ray head, 2 CPUs", collect_cmd(out, overlay, "--ray", head.address), head.env,
                                      head.workers))
            finally:
                head.stop()
            outs.append(out)
        elif not args.no_ray:
            print("ray is not importable: the Ray run is left out (pip install -e '.[cluster]')")
        load_after = os.getloadavg()[0]

        base = n_int / runs[0].wall_s
        print()
        print("| runner | interactions/s | wall s | speed-up | peak RSS per worker | driver RSS |")
        print("|---|---|---|---|---|---|")
        for run in runs:
            rate = n_int / run.wall_s
            print(f"| {run.runner} | {rate:.1f} | {run.wall_s:.1f} | {rate / base:.2f} | {worker_rss(run)} | "
                  f"{run.driver_kb // MIB} MiB |")
        print()
        for run in runs:
            peaks = ", ".join(f"{kb // MIB}{'' if p in run.busy or not run.runner.startswith('Ray') else ' idle'}"
                              for p, kb in sorted(run.peak_kb.items()))
            print(f"peak RSS of each worker, {run.runner}: {peaks} MiB")
        print(f"load average after the runs: {load_after:.1f}")
        digests = {out.name: content_digest(out) for out in outs}
        if len(set(digests.values())) == 1:
            print(f"all {len(digests)} datasets have the same content digest: {next(iter(digests.values()))}")
        else:
            for name, d in digests.items():
                print(f"  {name}: {d}")
            sys.exit("the datasets differ")
        if args.keep is not None:
            print(f"datasets kept in {root}")


if __name__ == "__main__":
    main()
