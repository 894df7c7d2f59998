"""The rosbridge v2 protocol and the ROS 1 messages the Fetch arm needs, as pure functions (no I/O).

rosbridge (``rosbridge_websocket``, port 9090 by default, docs/hardware.md#rosbridge) exchanges JSON objects with an
``op`` field: ``advertise``, ``publish``, ``subscribe``, ``unsubscribe`` (and service calls, not used
here). A ROS 1 action is five topics under its server name (roslibpy's ``ActionClient`` does the same):
``goal`` (``<Action>Goal``), ``cancel`` (``actionlib_msgs/GoalID``), ``status``
(``actionlib_msgs/GoalStatusArray``), ``feedback`` and ``result`` (``<Action>Result``). Durations and
stamps are ``{secs, nsecs}``.

The arm's action is ``control_msgs/FollowJointTrajectoryAction`` on ``arm_controller/follow_joint_trajectory``
(7 joints) or ``arm_with_torso_controller/follow_joint_trajectory`` (the torso first, 8 joints); the torso
alone is ``torso_controller/follow_joint_trajectory`` (C.1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np

TRAJECTORY_ACTION = "control_msgs/FollowJointTrajectoryAction"
JOINT_STATES = ("/joint_states", "sensor_msgs/JointState")


class GoalStatus(IntEnum):
    """actionlib_msgs/GoalStatus (C.3)."""

    PENDING = 0
    ACTIVE = 1
    PREEMPTED = 2
    SUCCEEDED = 3
    ABORTED = 4
    REJECTED = 5
    PREEMPTING = 6
    RECALLING = 7
    RECALLED = 8
    LOST = 9

    @property
    def terminal(self) -> bool:
        return self in (GoalStatus.PREEMPTED, GoalStatus.SUCCEEDED, GoalStatus.ABORTED, GoalStatus.REJECTED,
                        GoalStatus.RECALLED, GoalStatus.LOST)


TRAJECTORY_ERRORS = {0: "SUCCESSFUL", -1: "INVALID_GOAL", -2: "INVALID_JOINTS", -3: "OLD_HEADER_TIMESTAMP",
                     -4: "PATH_TOLERANCE_VIOLATED", -5: "GOAL_TOLERANCE_VIOLATED"}
"""control_msgs/FollowJointTrajectoryResult error codes."""


def action_topics(server: str, action_type: str) -> dict[str, tuple[str, str]]:
    """The five topics of a ROS 1 action: name -> (topic, message type)."""
    server = "/" + server.strip("/")
    pkg = action_type[: -len("Action")] if action_type.endswith("Action") else action_type
    return {"goal": (f"{server}/goal", f"{pkg}ActionGoal"), "cancel": (f"{server}/cancel", "actionlib_msgs/GoalID"),
            "status": (f"{server}/status", "actionlib_msgs/GoalStatusArray"),
            "feedback": (f"{server}/feedback", f"{pkg}ActionFeedback"),
            "result": (f"{server}/result", f"{pkg}ActionResult")}


# --- rosbridge operations ------------------------------------------------------------------------------------
def op_advertise(topic: str, msg_type: str, op_id: str) -> dict[str, Any]:
    return {"op": "advertise", "id": op_id, "topic": topic, "type": msg_type}


def op_subscribe(topic: str, msg_type: str, op_id: str) -> dict[str, Any]:
    return {"op": "subscribe", "id": op_id, "topic": topic, "type": msg_type, "throttle_rate": 0, "queue_length": 1}


def op_publish(topic: str, msg: dict[str, Any]) -> dict[str, Any]:
    return {"op": "publish", "topic": topic, "msg": msg}


# --- messages ------------------------------------------------------------------------------------------------
def ros_time(t: float) -> dict[str, int]:
    """A non-negative time or duration in seconds as ``{secs, nsecs}``."""
    t = max(0.0, float(t))
    secs = int(math.floor(t))
    nsecs = int(round((t - secs) * 1e9))
    if nsecs >= 1_000_000_000:
        secs, nsecs = secs + 1, nsecs - 1_000_000_000
    return {"secs": secs, "nsecs": nsecs}


def seconds(stamp: dict[str, Any]) -> float:
    """``{secs, nsecs}`` to seconds."""
    return float(stamp.get("secs", 0)) + 1e-9 * float(stamp.get("nsecs", 0))


def header(stamp: float = 0.0) -> dict[str, Any]:
    return {"seq": 0, "stamp": ros_time(stamp), "frame_id": ""}


def trajectory_goal(joint_names: Sequence[str], times: np.ndarray, positions: np.ndarray,
                    velocities: np.ndarray, goal_time_tolerance: float = 0.5) -> dict[str, Any]:
    """A control_msgs/FollowJointTrajectoryGoal: one point per sample (positions, velocities,
    ``time_from_start``); a zero header stamp means "start now"."""
    points = [{"positions": [float(v) for v in q], "velocities": [float(v) for v in dq], "accelerations": [],
               "effort": [], "time_from_start": ros_time(t)}
              for t, q, dq in zip(times, positions, velocities, strict=True)]
    return {"trajectory": {"header": header(), "joint_names": list(joint_names), "points": points},
            "path_tolerance": [], "goal_tolerance": [], "goal_time_tolerance": ros_time(goal_time_tolerance)}


def action_goal(goal_id: str, goal: dict[str, Any], stamp: float) -> dict[str, Any]:
    """The ``<Action>Goal`` wrapper published on the goal topic."""
    return {"header": header(stamp), "goal_id": {"stamp": ros_time(stamp), "id": goal_id}, "goal": goal}


def goal_id(goal_id_: str) -> dict[str, Any]:
    """An actionlib_msgs/GoalID (what the cancel topic carries)."""
    return {"stamp": ros_time(0.0), "id": goal_id_}


@dataclass(frozen=True)
class GoalState:
    """What the action server last said of one goal: status, its text, and (from the result topic) the
    result message, if any."""

    status: GoalStatus
    text: str = ""
    result: dict[str, Any] | None = None

    def describe(self) -> str:
        code = (self.result or {}).get("error_code")
        detail = f", error {TRAJECTORY_ERRORS.get(int(code), code)}" if code not in (None, 0) else ""
        err = (self.result or {}).get("error_string") or ""
        text = "; ".join(t for t in (self.text, err) if t)
        return f"{self.status.name.lower()}{detail}" + (f" ({text})" if text else "")


def _goal_status(st: dict[str, Any]) -> GoalStatus:
    """The ``status`` of an actionlib_msgs/GoalStatus; LOST when it is missing or unknown."""
    try:
        return GoalStatus(int(st.get("status", 9)))
    except ValueError:
        return GoalStatus.LOST


def parse_status_array(msg: dict[str, Any]) -> dict[str, GoalState]:
    """actionlib_msgs/GoalStatusArray -> goal id -> state."""
    out = {}
    for st in msg.get("status_list", []) or []:
        gid = (st.get("goal_id") or {}).get("id", "")
        out[gid] = GoalState(_goal_status(st), str(st.get("text", "")))
    return out


def parse_result(msg: dict[str, Any]) -> tuple[str, GoalState]:
    """``<Action>Result`` -> (goal id, state with the result)."""
    st = msg.get("status") or {}
    return (st.get("goal_id") or {}).get("id", ""), GoalState(_goal_status(st), str(st.get("text", "")),
                                                               msg.get("result"))


@dataclass(frozen=True)
class JointSample:
    position: float
    velocity: float
    effort: float


def parse_joint_state(msg: dict[str, Any]) -> dict[str, JointSample]:
    """sensor_msgs/JointState -> name -> (position, velocity, effort); missing arrays read as 0."""
    names = msg.get("name") or []
    pos = msg.get("position") or []
    vel = msg.get("velocity") or []
    eff = msg.get("effort") or []

    def at(values: Sequence[float], i: int) -> float:
        return float(values[i]) if i < len(values) and values[i] is not None else 0.0

    return {str(n): JointSample(at(pos, i), at(vel, i), at(eff, i)) for i, n in enumerate(names)}
