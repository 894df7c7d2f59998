"""The rosbridge link: the only module that touches the websocket library.

Why not roslibpy (docs/hardware.md#why-not-roslibpy): its default transport runs on a Twisted reactor that cannot be
restarted in a process (``ReactorNotRestartable`` after ``terminate()``, #56), it fails to reconnect after
a close or a rosbridge restart and does not resubscribe (#29, #44, #98, #108, #121), and it pulls Twisted,
Autobahn and their TLS stack. The few operations the arm needs (advertise, publish, subscribe) are a
page of JSON over ``websockets``' threaded client, which can be opened and closed any number of times.

:class:`RosbridgeLink` keeps what was advertised and subscribed and replays it after
:meth:`~RosbridgeLink.reconnect`; a reader thread dispatches incoming ``publish`` messages to the
subscribers' callbacks and sets :attr:`~RosbridgeLink.lost` when the connection drops.
:class:`ActionClient` is a ROS 1 action client over five topics.
"""

from __future__ import annotations

import itertools
import json
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from gws.hal.errors import DeviceConnectionError, DeviceTimeout
from gws.hal.fetch import messages

log = logging.getLogger(__name__)

Callback = Callable[[dict[str, Any]], None]


class RosbridgeLink:
    """A rosbridge v2 websocket client. ``device`` names the device in error messages."""

    def __init__(self, url: str, *, connect_timeout: float = 5.0, device: str = "arm") -> None:
        self.url, self.connect_timeout, self.device = url, float(connect_timeout), device
        self._ws: Any = None
        self._reader: threading.Thread | None = None
        self._send_lock = threading.Lock()
        self._subs: dict[str, tuple[str, list[Callback]]] = {}
        self._adverts: dict[str, str] = {}
        self._ids = itertools.count(1)
        self._closing = False
        self.lost = threading.Event()
        """Set when the connection dropped (not by :meth:`close`)."""

    @property
    def connected(self) -> bool:
        return self._ws is not None and not self.lost.is_set()

    def connect(self) -> None:
        """Opens the websocket (within ``connect_timeout``) and replays advertisements and subscriptions.
        Raises :class:`DeviceConnectionError` when the server cannot be reached or does not answer."""
        from websockets.exceptions import InvalidHandshake, InvalidURI
        from websockets.sync.client import connect

        self._close_socket()
        try:
            ws = connect(self.url, open_timeout=self.connect_timeout, close_timeout=1.0, max_size=None,
                         ping_interval=None)
        except TimeoutError as e:
            raise DeviceConnectionError(f"rosbridge at {self.url} did not answer within {self.connect_timeout:g} s",
                                        device=self.device) from e
        except (OSError, InvalidHandshake, InvalidURI) as e:
            raise DeviceConnectionError(f"cannot connect to rosbridge at {self.url}: {e}", device=self.device) from e
        ws.__enter__()  # the connection's context is entered here and left by the reader thread at its end
        self._ws = ws
        self._closing = False
        self.lost.clear()
        self._reader = threading.Thread(target=self._read, args=(ws,), name="rosbridge-reader", daemon=True)
        self._reader.start()
        for topic, msg_type in self._adverts.items():
            self._send(messages.op_advertise(topic, msg_type, f"advertise:{topic}:{next(self._ids)}"))
        for topic, (msg_type, _) in self._subs.items():
            self._send(messages.op_subscribe(topic, msg_type, f"subscribe:{topic}:{next(self._ids)}"))

    def reconnect(self) -> None:
        """Drops the current socket, if any, and connects again (see :meth:`connect`)."""
        self.connect()

    def close(self) -> None:
        """Closes the connection for good (subscriptions are forgotten)."""
        self._closing = True
        self._close_socket()
        self._subs.clear()
        self._adverts.clear()

    def _close_socket(self) -> None:
        ws, self._ws = self._ws, None
        if ws is not None:
            self._closing = True
            try:
                ws.close()
            except Exception:  # noqa: BLE001 - a broken socket closes as well as it can
                pass
        reader, self._reader = self._reader, None
        if reader is not None and reader is not threading.current_thread():
            reader.join(timeout=2.0)

    # --- operations ------------------------------------------------------------------------------------
    def advertise(self, topic: str, msg_type: str) -> None:
        """Advertises now when connected, and after every (re)connect."""
        self._adverts[topic] = msg_type
        if self.connected:
            self._send(messages.op_advertise(topic, msg_type, f"advertise:{topic}:{next(self._ids)}"))

    def subscribe(self, topic: str, msg_type: str, callback: Callback) -> None:
        """Subscribes now when connected, and after every (re)connect; ``callback(msg)`` runs on the reader
        thread."""
        entry = self._subs.get(topic)
        if entry is None:
            self._subs[topic] = (msg_type, [callback])
            if self.connected:
                self._send(messages.op_subscribe(topic, msg_type, f"subscribe:{topic}:{next(self._ids)}"))
        else:
            entry[1].append(callback)

    def publish(self, topic: str, msg: dict[str, Any]) -> None:
        self._send(messages.op_publish(topic, msg))

    def _send(self, obj: dict[str, Any]) -> None:
        ws = self._ws
        if ws is None or self.lost.is_set():
            raise DeviceConnectionError(f"not connected to rosbridge at {self.url}", device=self.device)
        from websockets.exceptions import ConnectionClosed

        text = json.dumps(obj)
        try:
            with self._send_lock:
                ws.send(text)
        except (ConnectionClosed, OSError) as e:
            self.lost.set()
            raise DeviceConnectionError(f"the link to rosbridge at {self.url} dropped: {e}", device=self.device) from e

    def _read(self, ws: Any) -> None:
        from websockets.exceptions import ConnectionClosed

        try:
            for raw in ws:
                try:
                    msg = json.loads(raw)
                except (TypeError, ValueError):
                    log.warning("rosbridge: a message that is not JSON: %.80r", raw)
                    continue
                if not isinstance(msg, dict):  # valid JSON, but no rosbridge operation
                    log.warning("rosbridge: a message that is not a JSON object: %.80r", raw)
                    continue
                if msg.get("op") == "publish":
                    topic = msg.get("topic", "")
                    entry = self._subs.get(topic) if isinstance(topic, str) else None
                    body = msg.get("msg")
                    for cb in entry[1] if entry else ():
                        try:
                            cb(body if isinstance(body, dict) else {})
                        except Exception:  # noqa: BLE001 - a callback's bug must not kill the reader
                            log.exception("rosbridge: callback for %s failed", msg.get("topic"))
                elif msg.get("op") == "status" and msg.get("level") in ("error", "warning"):
                    log.warning("rosbridge: %s", msg.get("msg"))
        except ConnectionClosed:
            pass
        except OSError as e:
            log.warning("rosbridge: read failed: %s", e)
        finally:
            try:
                ws.__exit__(None, None, None)
            except Exception:  # noqa: BLE001 - closing a broken socket
                pass
        if not self._closing and ws is self._ws:
            self.lost.set()
            log.error("rosbridge: the link to %s dropped", self.url)


class ActionClient:
    """A ROS 1 action client over rosbridge topics (as roslibpy's ``ActionClient``): goals, cancels, the
    status array and results, tracked per goal id. Callbacks run on the link's reader thread."""

    def __init__(self, link: RosbridgeLink, server: str, action_type: str = messages.TRAJECTORY_ACTION) -> None:
        self.link, self.server = link, "/" + server.strip("/")
        self.topics = messages.action_topics(server, action_type)
        self._lock = threading.Lock()
        self._states: dict[str, messages.GoalState] = {}
        self._status_seen = threading.Event()
        self._ids = itertools.count(1)

    def setup(self) -> None:
        """Advertises the goal and cancel topics and subscribes to status and result (for every
        (re)connect of the link); the server counts as unheard until its next status."""
        self._status_seen.clear()
        t = self.topics
        for name in ("goal", "cancel"):
            self.link.advertise(t[name][0], t[name][1])
        self.link.subscribe(t["status"][0], t["status"][1], self._on_status)
        self.link.subscribe(t["result"][0], t["result"][1], self._on_result)

    @property
    def heard(self) -> bool:
        """Whether a status message of the server has arrived."""
        return self._status_seen.is_set()

    def wait_for_server(self, timeout: float) -> None:
        """Waits for a status message (the server publishes them all the time, C.3: roslibpy waits 3 s)."""
        if not self._status_seen.wait(timeout):
            raise DeviceTimeout(f"no action server at {self.server}: no status within {timeout:g} s",
                                device=self.link.device)

    def send(self, goal: dict[str, Any]) -> str:
        """Publishes a goal; returns its id."""
        gid = f"gws_{next(self._ids)}_{int(time.time() * 1000)}"
        with self._lock:
            self._states[gid] = messages.GoalState(messages.GoalStatus.PENDING)
        self.link.publish(self.topics["goal"][0], messages.action_goal(gid, goal, time.time()))
        return gid

    def cancel(self, gid: str) -> None:
        self.link.publish(self.topics["cancel"][0], messages.goal_id(gid))

    def state(self, gid: str) -> messages.GoalState | None:
        with self._lock:
            return self._states.get(gid)

    def forget(self, gid: str) -> None:
        with self._lock:
            self._states.pop(gid, None)

    def _on_status(self, msg: dict[str, Any]) -> None:
        self._status_seen.set()
        states = messages.parse_status_array(msg)
        with self._lock:
            for gid, st in states.items():
                old = self._states.get(gid)
                if old is not None and not old.status.terminal:  # a result already read stays
                    self._states[gid] = st

    def _on_result(self, msg: dict[str, Any]) -> None:
        gid, st = messages.parse_result(msg)
        with self._lock:
            if gid in self._states:
                self._states[gid] = st
