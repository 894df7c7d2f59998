"""A rosbridge v2 server on loopback that emulates the Fetch's trajectory controllers and joint states.

It speaks the protocol the real ``rosbridge_websocket`` speaks (JSON ``op`` messages over a websocket,
docs/hardware.md#rosbridge) for what :mod:`gws.hal.fetch.rosbridge` uses:

- ``/joint_states`` (``sensor_msgs/JointState``) at ``rate_hz``: the torso, the seven arm joints and the
  head, with positions, velocities and efforts;
- the ROS 1 actions ``arm_controller/follow_joint_trajectory`` (7 joints),
  ``arm_with_torso_controller/follow_joint_trajectory`` (torso first, 8) and
  ``torso_controller/follow_joint_trajectory``: a goal on ``.../goal`` is executed in real time
  (positions interpolated between its points), ``.../status`` is published at ``rate_hz`` and
  ``.../result`` when a goal ends; ``.../cancel`` preempts; a new goal preempts the running one; goals for
  the wrong joints are rejected (``INVALID_JOINTS``), as a JointTrajectoryController does.

Faults for tests: :meth:`fail_next_goal` (aborted after a delay, with a text and error code),
:meth:`stall_next_goal` (accepted, never finishes), :meth:`reject_next_goal`, :meth:`drop_connections`
(and ``drop_after`` a goal has run that long), :attr:`silent` (no status: no action server),
:attr:`external_effort` (joint efforts added, as a contact would). Everything received is recorded
(:attr:`goals`, :attr:`cancels`).

``python -m gws.hal.emulators.rosbridge_server --port 9090`` runs one until Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import logging
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gws.hal.emulators import serve_until_stopped

log = logging.getLogger(__name__)

ARM = ("shoulder_pan_joint", "shoulder_lift_joint", "upperarm_roll_joint", "elbow_flex_joint",
       "forearm_roll_joint", "wrist_flex_joint", "wrist_roll_joint")
TORSO = "torso_lift_joint"
CONTROLLERS = {"arm_controller": ARM, "arm_with_torso_controller": (TORSO, *ARM), "torso_controller": (TORSO,)}
HEAD = ("head_pan_joint", "head_tilt_joint")
TUCKED = {TORSO: 0.05, **dict(zip(ARM, (1.32, 1.40, -0.2, 1.72, 0.0, 1.66, 0.0), strict=True)),
          HEAD[0]: 0.0, HEAD[1]: 0.0}
"""The Fetch as it wakes up: torso down, arm tucked (fetch_teleop tuck_arm.py,
docs/hardware.md#controllers-and-topics)."""

PENDING, ACTIVE, PREEMPTED, SUCCEEDED, ABORTED, REJECTED = 0, 1, 2, 3, 4, 5


def _stamp(t: float) -> dict[str, int]:
    secs = int(t)
    return {"secs": secs, "nsecs": int((t - secs) * 1e9)}


def _seconds(d: dict[str, Any]) -> float:
    return float(d.get("secs", 0)) + 1e-9 * float(d.get("nsecs", 0))


@dataclass
class _Goal:
    gid: str
    controller: str
    joints: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray
    start: float
    status: int = ACTIVE
    text: str = ""
    error_code: int = 0
    fail_after: float | None = None
    fail: tuple[int, str, int] | None = None
    stall: bool = False


@dataclass
class _Client:
    conn: Any
    topics: set[str] = field(default_factory=set)
    lock: threading.Lock = field(default_factory=threading.Lock)


class RosbridgeEmulator:
    """The emulated robot side of rosbridge; ``start()`` serves on ``host:port`` (port 0: a free one)."""

    def __init__(self, *, host: str = "127.0.0.1", port: int = 0, rate_hz: float = 50.0,
                 positions: dict[str, float] | None = None) -> None:
        self.host, self.port, self.rate_hz = host, int(port), float(rate_hz)
        self.positions: dict[str, float] = dict(TUCKED if positions is None else {**TUCKED, **positions})
        self.velocities: dict[str, float] = dict.fromkeys(self.positions, 0.0)
        self.external_effort: dict[str, float] = {}
        """Joint name -> effort (N m) added to the published efforts, e.g. a contact's."""
        self.silent = False
        """When True no status is published (the action servers look absent)."""
        self.goals: list[dict[str, Any]] = []
        """Every goal received: controller, id, joint names, number of points, duration."""
        self.cancels: list[tuple[str, str]] = []
        """(controller, goal id) of every cancel received."""
        self.connections = 0
        self.drop_after: float | None = None
        """When set, connections are dropped once a goal has run this many seconds (then it resets)."""
        self._lock = threading.RLock()
        self._clients: list[_Client] = []
        self._active: dict[str, _Goal] = {}
        self._done: dict[str, list[_Goal]] = {c: [] for c in CONTROLLERS}
        self._next: tuple[str, Any] | None = None
        self._server: Any = None
        self._threads: list[threading.Thread] = []
        self._running = threading.Event()

    # --- running ---------------------------------------------------------------------------------------
    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def start(self) -> RosbridgeEmulator:
        from websockets.sync.server import serve

        self._server = serve(self._handle, self.host, self.port, ping_interval=None, max_size=None)
        self.port = int(self._server.socket.getsockname()[1])
        self._running.set()
        for target, name in ((self._server.serve_forever, "rosbridge-emulator"), (self._tick_loop, "rosbridge-tick")):
            t = threading.Thread(target=target, name=name, daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def stop(self) -> None:
        self._running.clear()
        if self._server is not None:
            self.drop_connections()
            self._server.shutdown()
            self._server = None
        for t in self._threads:
            t.join(timeout=2.0)
        self._threads.clear()

    def __enter__(self) -> RosbridgeEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- faults ----------------------------------------------------------------------------------------
    def fail_next_goal(self, after: float = 0.0, text: str = "path tolerance violated", error_code: int = -4) -> None:
        """The next goal is aborted ``after`` seconds into its execution."""
        self._next = ("fail", (after, text, error_code))

    def stall_next_goal(self) -> None:
        """The next goal goes active and never finishes (the arm does not move)."""
        self._next = ("stall", None)

    def reject_next_goal(self, text: str = "rejected by the emulator") -> None:
        self._next = ("reject", text)

    def drop_connections(self) -> None:
        """Closes every client connection at once (as a rosbridge restart or a network drop does)."""
        with self._lock:
            clients, self._clients = self._clients, []
        for c in clients:
            try:
                c.conn.close()
            except Exception:  # noqa: BLE001 - it may be closed already
                pass

    def active_goal(self, controller: str = "arm_controller") -> str | None:
        with self._lock:
            g = self._active.get(controller)
            return None if g is None else g.gid

    # --- connections -----------------------------------------------------------------------------------
    def _handle(self, conn: Any) -> None:
        client = _Client(conn)
        with self._lock:
            self._clients.append(client)
            self.connections += 1
        try:
            for raw in conn:
                try:
                    msg = json.loads(raw)
                except ValueError:
                    self._send(client, {"op": "status", "level": "error", "msg": "not JSON"})
                    continue
                self._on_message(client, msg)
        except Exception as e:  # noqa: BLE001 - a dropped client ends its handler
            log.debug("emulator: connection ended: %s", e)
        finally:
            with self._lock:
                if client in self._clients:
                    self._clients.remove(client)

    def _on_message(self, client: _Client, msg: dict[str, Any]) -> None:
        op = msg.get("op")
        topic = str(msg.get("topic", ""))
        if op == "subscribe":
            client.topics.add(topic)
        elif op == "unsubscribe":
            client.topics.discard(topic)
        elif op == "publish":
            for name in CONTROLLERS:
                base = f"/{name}/follow_joint_trajectory"
                if topic == f"{base}/goal":
                    self._on_goal(name, msg.get("msg") or {})
                elif topic == f"{base}/cancel":
                    self._on_cancel(name, (msg.get("msg") or {}).get("id", ""))
        elif op not in ("advertise", "unadvertise"):
            self._send(client, {"op": "status", "level": "error", "msg": f"unsupported op {op!r}"})

    def _on_goal(self, controller: str, msg: dict[str, Any]) -> None:
        gid = (msg.get("goal_id") or {}).get("id", "")
        traj = (msg.get("goal") or {}).get("trajectory") or {}
        names = tuple(traj.get("joint_names") or ())
        points = traj.get("points") or []
        times = np.array([_seconds(p.get("time_from_start") or {}) for p in points])
        positions = np.array([p.get("positions") or [] for p in points], dtype=np.float64)
        now = time.monotonic()
        with self._lock:
            self.goals.append({"controller": controller, "id": gid, "joint_names": names, "points": len(points),
                               "duration": float(times[-1]) if len(times) else 0.0})
            old = self._active.pop(controller, None)
            if old is not None:
                self._finish(old, PREEMPTED, "preempted by a new goal")
            goal = _Goal(gid, controller, names, times, positions, now)
            fault, self._next = self._next, None
            if set(names) != set(CONTROLLERS[controller]) or len(points) == 0 or positions.shape[1] != len(names):
                goal.error_code = -2
                self._finish(goal, REJECTED, f"joints {list(names)} are not those of {controller}")
                return
            if fault is not None and fault[0] == "reject":
                self._finish(goal, REJECTED, fault[1])
                return
            if fault is not None and fault[0] == "fail":
                after, text, code = fault[1]
                goal.fail_after, goal.fail = after, (ABORTED, text, code)
            if fault is not None and fault[0] == "stall":
                goal.stall = True
            self._active[controller] = goal

    def _on_cancel(self, controller: str, gid: str) -> None:
        with self._lock:
            self.cancels.append((controller, gid))
            goal = self._active.get(controller)
            if goal is not None and (gid in ("", goal.gid)):
                del self._active[controller]
                for j in goal.joints:
                    self.velocities[j] = 0.0
                self._finish(goal, PREEMPTED, "cancelled")

    def _finish(self, goal: _Goal, status: int, text: str) -> None:
        goal.status, goal.text = status, text
        done = self._done[goal.controller]
        done.append(goal)
        del done[:-10]
        self._publish(f"/{goal.controller}/follow_joint_trajectory/result", {
            "header": {"seq": 0, "stamp": _stamp(time.time()), "frame_id": ""},
            "status": {"goal_id": {"stamp": _stamp(0.0), "id": goal.gid}, "status": status, "text": text},
            "result": {"error_code": goal.error_code, "error_string": text if status == ABORTED else ""}})

    # --- the robot's side ------------------------------------------------------------------------------
    def _tick_loop(self) -> None:
        period = 1.0 / self.rate_hz
        next_t = time.monotonic()
        while self._running.is_set():
            self._tick(time.monotonic())
            next_t += period
            time.sleep(max(0.0, next_t - time.monotonic()))

    def _tick(self, now: float) -> None:
        with self._lock:
            for controller, goal in list(self._active.items()):
                t = now - goal.start
                if self.drop_after is not None and t >= self.drop_after:
                    self.drop_after = None
                    threading.Thread(target=self.drop_connections, daemon=True).start()
                if goal.fail is not None and goal.fail_after is not None and t >= goal.fail_after:
                    del self._active[controller]
                    status, text, code = goal.fail
                    goal.error_code = code
                    for j in goal.joints:
                        self.velocities[j] = 0.0
                    self._finish(goal, status, text)
                    continue
                if goal.stall:
                    continue
                q = np.array([np.interp(t, goal.times, goal.positions[:, i]) for i in range(len(goal.joints))])
                dt = 1e-3
                q2 = np.array([np.interp(t + dt, goal.times, goal.positions[:, i]) for i in range(len(goal.joints))])
                for j, v, v2 in zip(goal.joints, q, q2, strict=True):
                    self.positions[j] = float(v)
                    self.velocities[j] = float((v2 - v) / dt) if t < goal.times[-1] else 0.0
                if t >= goal.times[-1]:
                    del self._active[controller]
                    self._finish(goal, SUCCEEDED, "")
            names = list(self.positions)
            state = {"header": {"seq": 0, "stamp": _stamp(time.time()), "frame_id": ""}, "name": names,
                     "position": [self.positions[n] for n in names],
                     "velocity": [self.velocities[n] for n in names],
                     "effort": [self.external_effort.get(n, 0.0) for n in names]}
            statuses = {}
            if not self.silent:
                for controller in CONTROLLERS:
                    goals = list(self._done[controller])
                    if controller in self._active:
                        goals.append(self._active[controller])
                    statuses[controller] = {
                        "header": {"seq": 0, "stamp": _stamp(time.time()), "frame_id": ""},
                        "status_list": [{"goal_id": {"stamp": _stamp(0.0), "id": g.gid}, "status": g.status,
                                         "text": g.text} for g in goals]}
        self._publish("/joint_states", state)
        for controller, msg in statuses.items():
            self._publish(f"/{controller}/follow_joint_trajectory/status", msg)

    def _publish(self, topic: str, msg: dict[str, Any]) -> None:
        with self._lock:
            clients = [c for c in self._clients if topic in c.topics]
        for c in clients:
            self._send(c, {"op": "publish", "topic": topic, "msg": msg})

    def _send(self, client: _Client, obj: dict[str, Any]) -> None:
        text = json.dumps(obj)
        try:
            with client.lock:
                client.conn.send(text)
        except Exception:  # noqa: BLE001 - the client went away; its handler cleans up
            pass


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gws.hal.emulators.rosbridge_server",
                                 description="A rosbridge emulator of the Fetch arm's controllers and joint states")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=9090)
    ap.add_argument("--rate", type=float, default=50.0, help="joint_states and status rate, Hz")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO)
    emu = RosbridgeEmulator(host=args.host, port=args.port, rate_hz=args.rate).start()
    print(f"rosbridge emulator on {emu.url} (Ctrl-C to stop)", flush=True)
    return serve_until_stopped(emu.stop)


if __name__ == "__main__":
    raise SystemExit(main())
