"""Episode soak: simulated episodes back to back, watching for leaked pybullet clients, threads, file
handles and memory.

An episode is what ``gws-sim grasps`` and ``gws-run --sim`` repeat: the session's next scene
(:meth:`~gws.app.wiring.SimSession.begin_episode`: the last object removed, the next one of the set placed
at a random pose and settled) and one random grasp around it (:class:`~gws.app.sim_cli.GraspBench`'s
policy, through :func:`~gws.skills.interaction.run_grasp`: approach, close, lift, judge, open). The session
is closed and a new one built every ``--rebuild-every`` episodes (0: one session for the whole run), so
both the episode loop and a session's build and close are soaked.

Counted at the start (after the first session is built and its first episode run, so that lazy
imports and caches are in) and every ``--every`` episodes: connected pybullet clients (client ids 0..1023
probed with ``getConnectionInfo``), ``threading.active_count()``, open file descriptors
(``/proc/self/fd``) and RSS; the RSS slope is a least-squares fit per 100 episodes.

    python bench/soak_episodes.py --episodes 1000      # --config config.emulated.yaml: through the drivers
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet
from _timing import rss_kib

from gws.app.config import load_config
from gws.app.wiring import SimSession, episode_rng

MAX_CLIENTS = 1024
"""pybullet's MAX_PHYSICS_CLIENTS: every id a connection can get."""


def pybullet_clients() -> int:
    """Connected pybullet clients of this process (any id)."""
    return sum(pybullet.getConnectionInfo(physicsClientId=i)["isConnected"] for i in range(MAX_CLIENTS))


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


@dataclass(frozen=True)
class Counts:
    episode: int
    clients: int
    threads: int
    fds: int
    rss_kib: int

    def __str__(self) -> str:
        return (f"episode {self.episode:5d}: {self.clients} pybullet clients, {self.threads} threads, {self.fds} fds, "
                f"RSS {self.rss_kib / 1024:.1f} MiB")


def counts(episode: int) -> Counts:
    return Counts(episode, pybullet_clients(), threading.active_count(), open_fds(), rss_kib())


@dataclass
class EpisodeSoak:
    episodes: int
    sessions: int
    successes: int
    wall_s: float
    samples: list[Counts] = field(default_factory=list)
    """Taken between episodes, the session open; the last one after the final close."""
    closed: Counts | None = None
    """After the last session is closed."""
    before: Counts | None = None
    """Before the first session was built."""

    @property
    def start(self) -> Counts:
        return self.samples[0]

    @property
    def end(self) -> Counts:
        return self.samples[-1]

    def after_warmup(self, skip: float = 0.1) -> list[Counts]:
        """The samples from the first ``skip`` of the run on (the first objects' meshes, first allocations)."""
        return [c for c in self.samples if c.episode >= skip * self.episodes] or self.samples[-1:]

    def rss_slope_kib_per_100(self, skip: float = 0.1) -> float:
        """Least-squares RSS slope after the warm-up, per 100 episodes."""
        kept = self.after_warmup(skip)
        if len(kept) < 3:
            return float("nan")
        x = np.array([c.episode for c in kept], dtype=np.float64)
        y = np.array([c.rss_kib for c in kept], dtype=np.float64)
        return float(np.polyfit(x, y, 1)[0] * 100.0)


def soak(episodes: int, *, config: list[str] | None = None, rebuild_every: int = 100, every: int = 10,
         seed: int = 0, objects: str | None = None, progress: bool = False) -> EpisodeSoak:
    """Runs ``episodes`` episodes (module docstring)."""
    from gws.app.wiring import initial_policy
    from gws.skills.interaction import run_grasp

    cfg = load_config(config)
    policy = initial_policy(cfg)
    out = EpisodeSoak(0, 0, 0, 0.0, before=counts(0))
    session: SimSession | None = None
    t0 = time.perf_counter()
    try:
        for i in range(episodes):
            if session is None:
                session = SimSession(cfg, gui=False, seed=seed, objects=objects)
                session.start()
                out.sessions += 1
            rng = episode_rng(seed, i)
            session.begin_episode(i, rng)
            pos = session.world.object_pose()[0]
            for _ in range(50):  # redrawn while the arm refuses the pose (fingers into a wall), as gws-sim does
                pose, mode = policy(float(pos[0]), float(pos[1]), rng=rng)
                record = run_grasp(session.robot, pose, mode, cfg.grasp, session.judge)
                if record.reachable:
                    break
            out.successes += bool(record.success)
            out.episodes += 1
            done = i + 1
            if done == 1 or done % every == 0 or done == episodes:
                out.samples.append(counts(done))
                if progress and (done == 1 or done % (10 * every) == 0):
                    print(f"  {out.samples[-1]}  ({time.perf_counter() - t0:.0f} s)", flush=True)
            if rebuild_every and done % rebuild_every == 0 and done < episodes:
                session.close()
                session = None
    finally:
        if session is not None:
            session.close()
    out.wall_s = time.perf_counter() - t0
    out.closed = counts(out.episodes)
    return out


def report(r: EpisodeSoak) -> str:
    s, e = r.start, r.end
    lines = [f"episode soak: {r.episodes} episodes in {r.sessions} sessions, {r.wall_s:.0f} s wall "
             f"({r.episodes / r.wall_s:.2f} episodes/s), {r.successes} grasps held",
             f"  before the first session: {r.before}",
             f"  start (after episode 1): {s}",
             f"  after the warm-up:       {r.after_warmup()[0]}",
             f"  end:                     {e}",
             f"  all sessions closed:     {r.closed}",
             f"  growth start -> end: clients {e.clients - s.clients:+d}, threads {e.threads - s.threads:+d}, "
             f"fds {e.fds - s.fds:+d}, RSS {(e.rss_kib - s.rss_kib) / 1024:+.1f} MiB; RSS slope "
             f"{r.rss_slope_kib_per_100():+.0f} KiB per 100 episodes after the warm-up (first tenth; "
             f"{len(r.after_warmup())} of {len(r.samples)} samples)"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1000, help="how many (default 1000)")
    ap.add_argument("--rebuild-every", type=int, default=100,
                    help="close the session and build a new one every N episodes (default 100; 0: never)")
    ap.add_argument("--every", type=int, default=10, help="count every N episodes (default 10)")
    ap.add_argument("--config", type=Path, action="append", metavar="FILE", help="laid over config.yaml")
    ap.add_argument("--objects", help="object set (default: sim.objects of the config)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    r = soak(args.episodes, config=None if args.config is None else [str(p) for p in args.config],
             rebuild_every=args.rebuild_every, every=args.every, seed=args.seed, objects=args.objects,
             progress=True)
    print(report(r))
    s, e = r.start, r.end
    leaked = e.clients > s.clients or e.threads > s.threads or e.fds > s.fds
    return 1 if leaked else 0


if __name__ == "__main__":
    sys.exit(main())
