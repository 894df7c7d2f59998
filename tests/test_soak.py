"""Short versions of the soaks in ``bench/`` (docs/benchmarks.md, "Soak"): the sensor pipeline at 3 x 1 kHz
through ptys for a few seconds, and simulated episodes back to back with sessions rebuilt between them."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"

def test_three_daqs_at_1khz_lose_no_frame_with_bounded_latency_and_flat_memory(
        bench_script: Callable[[str], ModuleType]) -> None:
    soak = bench_script("soak_sensors")
    r = soak.soak(6.0)
    print(soak.report(r))
    for written, tally in zip(r.written, r.tallies, strict=True):
        assert written > 5500  # 1 kHz for 6 s, less the connection
        assert tally.decoded == written and tally.gaps == 0 and tally.repeats == 0
    assert r.dropped_bytes == [0, 0, 0]
    # A 5 ms poll and 2 ms emulator ticks give p50 3 ms, p99 8 ms on a quiet machine; the bounds leave room for
    # a shared one (both cores busy: p50 9 ms, p99 350 ms over 3 s). Above 0.5 s the dead-sensor timeout raises.
    assert r.latency_ms(50) < 25.0
    assert r.latency_ms(99) < 250.0
    assert r.latency_max_ms < 500.0
    assert r.rss_kib[-1] - r.rss_after_warmup_kib() < 4 * 1024


@pytest.mark.parametrize(("config", "episodes", "rebuild"), [(None, 20, 10), ("config.emulated.yaml", 6, 3)],
                         ids=["sim", "through-the-drivers"])
def test_episodes_back_to_back_leak_no_client_thread_or_file(config: str | None, episodes: int,
                                                             rebuild: int,
                                                             bench_script: Callable[[str], ModuleType]) -> None:
    soak = bench_script("soak_episodes")
    paths = None if config is None else [str(BENCH.parent / config)]
    r = soak.soak(episodes, config=paths, rebuild_every=rebuild, every=1)
    print(soak.report(r))
    assert r.episodes == episodes and r.sessions == episodes // rebuild
    start, end, before, closed = r.start, r.end, r.before, r.closed
    assert start.clients == 1
    assert (end.clients, end.threads, end.fds) == (start.clients, start.threads, start.fds)
    for c in r.samples:  # no growth inside a session either (a DIRECT client per query, a thread per grasp)
        assert (c.clients, c.threads, c.fds) == (start.clients, start.threads, start.fds), c
    assert (closed.clients, closed.threads, closed.fds) == (before.clients, before.threads, before.fds)
    assert end.rss_kib - start.rss_kib < 32 * 1024
