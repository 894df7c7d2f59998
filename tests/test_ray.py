"""``gws-collect --ray`` and the runner on a real Ray cluster: a local head on loopback, started by the test.

The head runs in its own mount namespace with an empty tmpfs over the folder that holds the datasets
(``unshare -m``, as root), so its workers cannot see the driver's output folder, as on a cluster without
a shared file system: the shards must travel back to the driver. Where ``unshare`` is not allowed the
head runs without it (the shards still travel back, but the test can no longer prove the workers could
not have written them).
"""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from gws.data.dataset import content_digest
from gws.data.plan import make_plan

pytest.importorskip("ray", reason="the cluster extra: pip install -e '.[cluster]'")

RAY = Path(sys.executable).with_name("ray")


@dataclass
class Head:
    address: str
    env: dict[str, str]
    hidden: Path
    """A folder the head's workers see as an empty tmpfs (when ``isolated``)."""
    isolated: bool


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _unshare_works() -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs none /mnt"], capture_output=True)
    return probe.returncode == 0


@pytest.fixture(scope="module")
def head() -> Iterator[Head]:
    """A Ray head of 2 CPUs on 127.0.0.1 with its own token, in its own process group (the teardown
    kills that group only: no ``ray stop``, which would stop every Ray on the machine)."""
    base = Path(tempfile.mkdtemp(prefix="gwsray-", dir="/tmp"))  # short: Ray's unix sockets live under it
    token = base / "token"
    token.write_text(secrets.token_hex(32))
    token.chmod(0o600)
    hidden = base / "hidden"
    hidden.mkdir()
    (hidden / "marker").write_text("the driver's side")
    port = _free_port()
    env = {**os.environ, "RAY_AUTH_TOKEN_PATH": str(token), "RAY_USAGE_STATS_ENABLED": "0"}
    start = [str(RAY), "start", "--head", "--block", f"--port={port}", "--node-ip-address=127.0.0.1",
             "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={base / 'ray'}"]
    isolated = _unshare_works()
    if isolated:  # the head and every worker it starts see an empty tmpfs over `hidden`
        start = ["unshare", "-m", "sh", "-c", 'mount -t tmpfs gws-hidden "$0" && test ! -e "$0/marker" && exec "$@"',
                 str(hidden), *start]
    log = (base / "head.log").open("w")
    proc = subprocess.Popen(start, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while "Ray runtime started" not in (base / "head.log").read_text():
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"the Ray head did not start:\n{(base / 'head.log').read_text()[-3000:]}")
            time.sleep(0.2)
        yield Head(f"127.0.0.1:{port}", env, hidden, isolated)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=30)
        log.close()
        shutil.rmtree(base, ignore_errors=True)


@pytest.fixture(scope="module")
def tiny(tiny_cfg: tuple[Path, object]) -> tuple[Path, object]:
    return tiny_cfg


@pytest.fixture(scope="module")
def local_reference(tiny_reference: Path) -> str:
    """The content digest of the tiny protocol collected on the local pool of two processes (conftest)."""
    return content_digest(tiny_reference)


def _collect_cmd(tiny_protocol: Path, out: Path, address: str, *extra: str) -> list[str]:
    return [sys.executable, "-m", "gws.app.collect", "--out", str(out), "--config", str(tiny_protocol), "--seed", "7",
            "--plain", "--ray", address, *extra]


def test_ray_collection_equals_the_local_pool_though_the_workers_cannot_see_the_folder(
        head: Head, tiny, local_reference: str) -> None:
    out = head.hidden / "ray-ds"
    run = subprocess.run(_collect_cmd(tiny[0], out, head.address), env=head.env, capture_output=True, text=True,
                         timeout=180)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "on Ray workers" in " ".join(run.stdout.split())
    plan = make_plan(tiny[1], seed=7)
    assert sorted(p.name for p in out.glob("*.h5")) == sorted(s.filename for s in plan)
    assert not list(out.glob("*.part"))  # the driver's atomic writes left no temporary file
    assert content_digest(out) == local_reference
    if not head.isolated:
        pytest.xfail("unshare -m is not allowed here: the workers could see the output folder")


def test_a_killed_ray_worker_keeps_the_finished_shards_and_the_rerun_completes(
        head: Head, tiny, local_reference: str) -> None:
    out = head.hidden / "killed-ds"
    cmd = _collect_cmd(tiny[0], out, head.address)
    proc = subprocess.Popen(cmd, env=head.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline, victim = time.monotonic() + 120, None
    while victim is None and time.monotonic() < deadline and proc.poll() is None:
        if list(out.glob("*.h5")):  # a shard has come back: kill a worker busy with another one
            victim = next(iter(_busy_ray_workers("collect_shard_bytes")), None)
        time.sleep(0.05)
    assert victim is not None and proc.poll() is None, "collection ended before a Ray worker could be killed"
    os.kill(victim, signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and "died" in err and "re-run the same command" in err, err[-3000:]
    assert "Traceback" not in err
    plan = make_plan(tiny[1], seed=7)
    kept = {p.name for p in out.glob("*.h5")}
    assert 1 <= len(kept) < len(plan)  # the killed worker's shard only is missing
    again = subprocess.run(cmd, env=head.env, capture_output=True, text=True, timeout=180)
    assert again.returncode == 0, again.stderr[-3000:]
    assert f"{len(plan) - len(kept)} of {len(plan)} shards collected now" in " ".join(again.stdout.split())
    assert content_digest(out) == local_reference


def _busy_ray_workers(function: str) -> list[int]:
    """The pids of Ray workers running ``function`` now (Ray names a busy worker ``ray::FUNCTION``)."""
    pids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                if (proc / "cmdline").read_bytes().startswith(f"ray::{function}".encode()):
                    pids.append(int(proc.name))
            except OSError:
                continue
    return pids


def test_a_wrong_address_or_a_missing_token_is_one_line(head: Head, tiny, tmp_path: Path) -> None:
    wrong = subprocess.run(_collect_cmd(tiny[0], tmp_path / "a", f"127.0.0.1:{_free_port()}"), env=head.env,
                           capture_output=True, text=True, timeout=60)
    lines = [ln for ln in wrong.stderr.splitlines() if ln.startswith("gws-collect:")]
    assert wrong.returncode == 2 and len(lines) == 1 and "no Ray head answers" in lines[0], wrong.stderr
    assert "Traceback" not in wrong.stderr and not (tmp_path / "a").exists()  # refused before anything was written
    env = {k: v for k, v in head.env.items() if k != "RAY_AUTH_TOKEN_PATH"}
    env["HOME"] = str(tmp_path)  # no ~/.ray/auth_token either
    no_token = subprocess.run(_collect_cmd(tiny[0], tmp_path / "b", head.address), env=env, capture_output=True,
                              text=True, timeout=60)
    lines = [ln for ln in no_token.stderr.splitlines() if ln.startswith("gws-collect:")]
    assert no_token.returncode == 2 and len(lines) == 1 and "authentication token" in lines[0], no_token.stderr
    assert "Traceback" not in no_token.stderr


def test_grasps_on_ray_equal_the_local_ones(head: Head, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from test_runner import GRASPS, run_grasps  # tests/ is on sys.path (pytest's rootdir conftest)

    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", head.env["RAY_AUTH_TOKEN_PATH"])
    assert run_grasps(GRASPS, ["--ray", head.address], tmp_path) == run_grasps(GRASPS, ["--jobs", "1"], tmp_path)
