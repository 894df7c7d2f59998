"""The simulated Robotiq 3-Finger gripper as the HAL sees it: commands, the 3F-like status, its options.

:class:`SimGripper` conforms to :class:`gws.hal.protocols.Gripper` over the body from
:mod:`gws.sim_backend.gripper_model`: it gates the commands as the 3F does (activation, mode changes, the
force cap of ``SafetyConfig.max_grip_force``), sets the state (:mod:`gws.sim_backend.gripper_state`) that
its :class:`~gws.sim_backend.finger_control.FingerController` runs from a pre-step callback of the
:class:`~gws.sim_backend.world.SimWorld` (the under-actuation: docs/sim-physics.md#under-actuation), and
reads the status back from the joints through the registers' model (:mod:`gws.sim_backend.finger_model`).
"""

from __future__ import annotations

import functools
from typing import Any

from gws.config import SafetyConfig
from gws.description.hand import SCISSOR_ANGLES
from gws.hal.lifecycle import Lifecycle
from gws.hal.limits import grip_command, grip_force_cap
from gws.hal.types import (
    FingerStatus,
    GripperMode,
    GripperStatus,
    InitStatus,
    MotionStatus,
    ObjectStatus,
    motion_status,
)
from gws.sim_backend.finger_control import FingerController
from gws.sim_backend.finger_model import finger_reading
from gws.sim_backend.gripper_model import GripperBody, set_pad_dynamics
from gws.sim_backend.options import SimGripperConfig
from gws.sim_backend.world import SimWorld

STATUS_MEMO = 4096
"""Statuses :meth:`SimGripper.status` remembers (an equal one is the same object) before it starts afresh."""


@functools.cache
def _motion_of(objects: tuple[ObjectStatus, ObjectStatus, ObjectStatus]) -> MotionStatus:
    """:func:`~gws.hal.types.motion_status` of the fingers' three flags, remembered (6^3 combinations at most;
    ``status()`` is read at every control period)."""
    return motion_status(objects)


class SimGripper(Lifecycle):
    """A Robotiq 3F in pybullet, conforming to :class:`gws.hal.protocols.Gripper`.

    ``activate()`` starts the 3F's activation: status ``ACTIVATING`` for ``activation_s`` of simulated
    time while the fingers open, then ``READY``. ``set_mode`` takes ``mode_change_s`` (status
    ``MODE_CHANGE``, the B/C scissor joints move); a ``go_to`` sent meanwhile starts when it completes,
    as on the real gripper. All motion happens as the world steps."""

    name = "gripper"

    def __init__(self, world: SimWorld, body: GripperBody, cfg: SimGripperConfig | None = None,
                 safety: SafetyConfig | None = None, name: str | None = None) -> None:
        super().__init__(name)
        self.world = world
        self.body = body
        self.cfg = cfg or SimGripperConfig()
        self.safety = safety or SafetyConfig()
        self.controller = FingerController(world, body)
        """The fingers' controller, which holds the state (:mod:`gws.sim_backend.finger_control`)."""
        self._status_memo: dict[tuple, GripperStatus] = {}
        self._link_finger = body.link_finger

    # --- lifecycle hooks -------------------------------------------------------------------------------
    def _on_connect(self) -> None:
        self.controller.connect()

    def _on_activate(self) -> None:
        ctl = self.controller
        s = ctl.state
        now = self.world.time
        s.init = InitStatus.ACTIVATING
        s.busy_from, s.busy_until = now, now + float(self.cfg.activation_s)
        s.scissor_from = ctl.scissor_angle()
        s.scissor_to = SCISSOR_ANGLES[s.mode.name.lower()]
        s.go_to, s.requested = True, 0
        s.pending = None
        ctl.start_opening(0)

    def _on_deactivate(self) -> None:
        ctl = self.controller
        s = ctl.state
        s.init = InitStatus.RESET
        s.go_to = False
        s.pending = None
        ctl.hold_all(ctl.joint_positions())

    def _on_disconnect(self) -> None:
        self.controller.disconnect()

    # --- commands --------------------------------------------------------------------------------------
    def set_mode(self, mode: GripperMode | str | int) -> None:
        """Starts a mode change (pinch / normal / wide / scissor); takes ``mode_change_s``."""
        self.require_active()
        mode = GripperMode.parse(mode)
        s = self.controller.state
        if mode is s.mode and s.init is InitStatus.READY:
            return
        now = self.world.time
        s.mode = mode
        s.init = InitStatus.MODE_CHANGE if s.init is not InitStatus.ACTIVATING else s.init
        s.scissor_from = self.controller.scissor_angle()
        s.scissor_to = SCISSOR_ANGLES[mode.name.lower()]
        s.busy_from = now
        s.busy_until = max(s.busy_until, now + float(self.cfg.mode_change_s))

    def go_to(self, position: int, speed: int = 255, force: int = 150) -> None:
        """Moves every finger towards ``position`` (0 open .. 255 closed) at ``speed`` with ``force``
        (0..255, capped by ``safety.max_grip_force``)."""
        self.require_active()
        position, speed, force = grip_command(position, speed, force, grip_force_cap(self.safety))
        s = self.controller.state
        if s.init is not InitStatus.READY:
            s.pending = (position, speed, force)
            return
        self.controller.start_go_to(position, speed, force)

    def stop(self) -> None:
        """Clears go-to: the fingers hold where they are."""
        self.require_active()
        s = self.controller.state
        s.go_to = False
        s.pending = None
        self.controller.stop()

    def status(self) -> GripperStatus:
        """The 3F status: activation, mode, motion, and per finger (echo, position, current, object)."""
        self.require_connected()
        ctl = self.controller
        s = ctl.state
        states = ctl.joint_states()
        requested = s.requested
        # without a go-to every finger reads AT_REQUEST, and so does gSTA
        if not s.go_to:
            objs = (ObjectStatus.AT_REQUEST,) * 3
        elif s.init is not InitStatus.READY:
            objs = (ObjectStatus.MOVING,) * 3
        else:
            objs = tuple(fs.status for fs in s.fingers)
        p0, c0 = finger_reading(states[0], states[1], states[2])
        p1, c1 = finger_reading(states[3], states[4], states[5])
        p2, c2 = finger_reading(states[6], states[7], states[8])
        active = self.is_active
        # the status is read at every control period and mostly repeats (fingers still, or all open): an
        # equal status is the same immutable object, looked up by its fields
        key = (active, s.mode, s.go_to, s.init, requested, objs, p0, c0, p1, c1, p2, c2)
        memo = self._status_memo
        st = memo.get(key)
        if st is None:
            if len(memo) >= STATUS_MEMO:
                memo.clear()
            st = memo[key] = GripperStatus(
                active, s.mode, s.go_to, s.init, _motion_of(objs),
                (FingerStatus(requested, p0, c0, objs[0]), FingerStatus(requested, p1, c1, objs[1]),
                 FingerStatus(requested, p2, c2, objs[2])), 0)
        return st

    # --- helpers for the other sim devices ---------------------------------------------------------------
    @property
    def mode(self) -> GripperMode:
        return self.controller.state.mode

    @property
    def command(self) -> tuple[int, int, int]:
        """The go-to in effect: (position, speed, force), the force already capped by the safety limit."""
        s = self.controller.state
        return (s.requested, s.speed, s.force)

    def reset_open(self) -> None:
        """Teleports the fingers to the open posture of the current mode (joint states, no dynamics) and
        leaves the gripper READY at position 0: for setting up a scene, not for use mid-grasp."""
        self.controller.reset_open(ready=self.is_active)


# --- options and builder (``gripper: {type: sim}``) -------------------------------------------------------
def build_gripper(options: SimGripperConfig, ctx: Any) -> SimGripper:
    """The 3F on the loaded body, its pads given the options' contact stiffness and damping (the fingertip
    sensor's dome: ``gripper.pad_stiffness``, ``gripper.pad_damping``)."""
    world = ctx.need_world("gripper", options)
    set_pad_dynamics(world.client, ctx.gripper_body, options.pad_stiffness, options.pad_damping)
    return SimGripper(world, ctx.gripper_body, options, ctx.config.safety)
