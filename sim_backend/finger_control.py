"""The simulated 3F's under-actuated finger controller: staged closing, one motor per finger, the stop.

:class:`FingerController` drives the fingers and the scissor joints of the body from
:mod:`gws.sim_backend.gripper_model` from a pre-step callback of the :class:`~gws.sim_backend.world.SimWorld`,
for the HAL façade :class:`~gws.sim_backend.gripper.SimGripper`. The 3F has one motor per finger behind a
linkage; the simulator emulates the under-actuation here (docs/sim-physics.md#under-actuation):

- closing runs one phalanx at a time in ``VELOCITY_CONTROL`` with a torque limit (2.0 / 1.2 / 0.6 Nm at
  full force); phalanges not yet started are held by weak ``POSITION_CONTROL`` (0.4 Nm), and while the
  proximal closes (stage 1) the distal is kept parallel to the palm normal;
- a phalanx hands over to the next when it (or a more distal link) touches something, stalls, or hits
  its software end-stop; phalanges that handed over on contact or stall go on squeezing (the *squeezers*),
  those at the end-stop are held there;
- one motor per finger: the phalanges it drives share its speed, each squeezer at most 1/n of its own
  rate (n driven phalanges), the active phalanx what the squeezers' measured motion leaves (never below
  1/n), so the pad never runs faster than the commanded fingertip speed however many phalanges wrap; a
  squeezer pushed back (opened) by more than :data:`RATCHET_RAD` is held where it got to (the 3F's drive
  is not back-driven);
- once every stage has handed over, the finger *stops* when its progress gains less than
  :data:`STOP_SHARE` of what the motor's speed would give over :data:`STOP_WINDOW_S` (the load holds the
  current-limited motor back: "if the current limit is exceeded, the finger stops", 2014 manual p.47),
  and every joint is then held where it stopped (:data:`LOCK_TORQUE`): a soft object's creep shows as a
  falling force, not as fingers following it in; a stopped finger that touches nothing for
  :data:`LOST_S` lost its object and closes again (the 3F goes on towards its requested position);
- the finger position 0..255 is the finger's progress along that staged closing
  (:mod:`gws.sim_backend.finger_model`, with the speed and force registers' joint rates and torques).

A little over 500 lines: one state machine, whose closing, opening, stop and re-close read and write the same
finger state at every physics step; the state (:mod:`gws.sim_backend.gripper_state`) and the registers'
arithmetic (:mod:`gws.sim_backend.finger_model`) are apart already.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

from gws.description.hand import J1_LIMITS, J2_LIMITS, J3_LIMITS, SCISSOR_ANGLES
from gws.hal.types import FINGERS, InitStatus, ObjectStatus
from gws.planners.bullet import pybullet as p
from gws.sim_backend.finger_model import (
    MAX_TORQUE,
    TRAVEL,
    free_configuration,
    joint_rates,
    open_rate,
    position_to_progress,
    progress,
    torque_scale,
)
from gws.sim_backend.gripper_model import GripperBody
from gws.sim_backend.gripper_state import FingerState, GripperState
from gws.sim_backend.world import SimWorld

LOCK_TORQUE = tuple(2.0 * t for t in MAX_TORQUE)
"""Nm holding the joints of a finger that stopped on contact: the non-backdrivable drive holds what the motor
could not push (twice the full-force torque; the object cannot open a stopped finger)."""
HOLD_TORQUE = 0.4
"""Nm holding a phalanx that has not started yet (it gives way when pushed: the fingers wrap)."""
OPEN_TORQUE = (3.0, 2.0, 1.0)
"""Nm used to open (the 3F opens at full force)."""
SCISSOR_TORQUE = 8.0
STALL_RATE = 0.1
"""rad/s below which the active phalanx counts as stalled ..."""
STALL_STEPS = 5
"""... for this many consecutive physics steps, once it has been active for ``MIN_ACTIVE_STEPS`` (the closing
runs at the physics rate, whatever the control tick)."""
MIN_ACTIVE_STEPS = 8
OPEN_MIN_ACTIVE_S = 8 / 240
"""An opening finger counts as stalled once it has opened for longer than this ..."""
OPEN_STALL_S = 15 / 240
"""... and moved slower than ``STALL_RATE`` for this long (the opening runs at the control tick)."""
RATCHET_RAD = 0.01
"""rad a squeezing phalanx may be pushed back (opened) before its drive holds it where it got to: the 3F's drive
is not back-driven by the object, so the finger cannot roll back around a corner while another phalanx wraps."""
STOP_SHARE = 0.25
"""Once every stage has handed over, the finger stops when its progress gains less than this share of what the
motor's speed would give (the proximal's rate) over :data:`STOP_WINDOW_S`: the load holds the current-limited
motor back (a rigid object at once; a soft one once its spring force nears the limit; a light object the finger
pushes along does not hold it back)."""
STOP_WINDOW_S = 0.05
"""s of simulated time over which the progress is judged (12 physics steps at 240 Hz)."""
LIMIT_EPS = 0.01
CONTACT_FORCE = 0.05
"""N of normal force that counts as touching."""
AT_TARGET_RAD = 0.03
"""Opening is complete when every joint is within this of its target."""
OPEN_PROGRESS_RAD = 0.005
LOST_S = 0.05
"""s a stopped finger may touch nothing before it counts as having lost its object and closes again."""
OPEN_STUCK_S = 0.25
"""An opening finger that gets no closer to its goal (by OPEN_PROGRESS_RAD) for this long is stopped by contact
while opening (gDTx = 1), as the 3F reports it, even if it jitters."""

_VEL, _POS = p.VELOCITY_CONTROL, p.POSITION_CONTROL
_LIMITS = (J1_LIMITS[1], J2_LIMITS[1], J3_LIMITS[1])
"""Upper limits of the three phalanges (the closing end-stops)."""


@dataclass(frozen=True)
class Ticks:
    """The opening's durations in control ticks of ``dt`` seconds (the opening runs once per tick and counts
    ticks).

    Each is the smallest whole number of ticks that lasts at least as long as its ``*_S`` constant: at
    240 Hz ticks (``physics.substeps: 1``) the counts the controller had before sub-stepping, 8, 15 and 60;
    at 120 Hz 4, 8 and 30."""

    open_min_active: int
    open_stall: int
    open_stuck: int
    lost: int

    @classmethod
    def at(cls, dt: float) -> Ticks:
        def n(seconds: float) -> int:
            return max(1, math.ceil(seconds / dt - 1e-9))

        return cls(n(OPEN_MIN_ACTIVE_S), n(OPEN_STALL_S), n(OPEN_STUCK_S), n(LOST_S))


class FingerController:
    """The fingers and scissor joints of one gripper body, driven from the world's callbacks.

    :attr:`state` is the whole gripper's (:mod:`gws.sim_backend.gripper_state`), which the façade
    (:class:`~gws.sim_backend.gripper.SimGripper`) sets from the HAL's commands and reads its status from;
    :meth:`connect` registers the pre-step callback and the save / restore of the state and of the motor
    commands with the world."""

    def __init__(self, world: SimWorld, body: GripperBody) -> None:
        self.world = world
        self.state = GripperState()
        c = world.client
        self._bid = body.body_id
        self._finger_joints = [body.joints[f] for f in FINGERS]
        self._all_joints = tuple(j for js in self._finger_joints for j in js)
        self._scissor_joints = [body.scissor["B"], body.scissor["C"]]
        self._get_joints = world.joint_states
        self._set_array = c.setJointMotorControlArray
        self._sent: dict[int, tuple[int, float, float]] = {}
        self._phalanx_of = {}
        for fi, f in enumerate(FINGERS):
            j1, j2, j3 = body.joints[f]
            self._phalanx_of.update({j1: (fi, 0), j2: (fi, 1), j3: (fi, 2), body.pads[f]: (fi, 2)})
        self._ticks = Ticks.at(world.dt)
        self._stop_steps = max(1, round(STOP_WINDOW_S * world.physics_hz))
        self._registered = False

    # --- what the façade asks for ----------------------------------------------------------------------
    def connect(self) -> None:
        """Registers the control with the world (once) and holds every finger where it is."""
        if not self._registered:
            self.world.add_pre_step(self._control)
            self.world.register_state(self._snapshot, self._restore)
            self._registered = True
        q = self.joint_positions()
        for fi in range(3):
            self.state.fingers[fi].hold = list(q[fi])
        self.hold_all(q)

    def disconnect(self) -> None:
        if self._registered and not self.world.closed:
            self.world.remove_callback(self._control)
            self.world.remove_callback(self._control_closing)
            self._registered = False

    def joint_states(self) -> list:
        """This physics step's ``getJointStates`` rows of the nine finger joints, finger by finger."""
        return self._get_joints(self._bid, self._all_joints)

    def stop(self) -> None:
        """Every finger holds where it is."""
        q = self.joint_positions()
        for fi, fs in enumerate(self.state.fingers):
            fs.closing = fs.opening = fs.locked = False
            fs.stage = 3
            fs.hold = list(q[fi])
        self.hold_all(q)

    def reset_open(self, ready: bool) -> None:
        """Teleports the fingers to the open posture of the current mode (joint states, no dynamics) and, when
        ``ready`` (the gripper is active), leaves the gripper READY at position 0
        (:meth:`~gws.sim_backend.gripper.SimGripper.reset_open`)."""
        c = self.world.client
        open_q = free_configuration(0.0)
        for js in self._finger_joints:
            for j, q in zip(js, open_q, strict=True):
                c.resetJointState(self._bid, j, q, 0.0)
        ang = SCISSOR_ANGLES[self.state.mode.name.lower()]
        c.resetJointState(self._bid, self._scissor_joints[0], ang, 0.0)
        c.resetJointState(self._bid, self._scissor_joints[1], -ang, 0.0)
        s = self.state
        if ready:
            s.init = InitStatus.READY
            s.busy_until = self.world.time
            s.scissor_from = s.scissor_to = ang
            s.go_to, s.requested, s.pending = True, 0, None
        for fs in s.fingers:
            fs.closing = fs.opening = fs.locked = False
            fs.stage = 3
            fs.status = ObjectStatus.AT_REQUEST
            fs.hold = list(open_q)
        self._sent.clear()
        self.world.invalidate_contacts()  # the joint states were reset within this step
        self.hold_all([list(open_q)] * 3)
        self._send_scissor(ang)

    # --- control -----------------------------------------------------------------------------------------
    def scissor_angle(self) -> float:
        return float(self.world.client.getJointState(self._bid, self._scissor_joints[0])[0])

    def joint_positions(self) -> list[list[float]]:
        st = self._get_joints(self._bid, self._all_joints)
        return [[st[3 * i + k][0] for k in range(3)] for i in range(3)]

    def start_go_to(self, position: int, speed: int, force: int) -> None:
        s = self.state
        s.go_to, s.requested, s.speed, s.force = True, position, speed, force
        q = self.joint_positions()
        target = position_to_progress(position)
        for fi, fs in enumerate(s.fingers):
            u = progress(*q[fi])
            fs.target_u = target
            fs.active_steps = fs.still_steps = 0
            fs.locked = False
            if position >= 255 or target > u + 1e-3:
                fs.closing, fs.opening = True, False
                fs.squeeze = [False, False, False]
                fs.at_limit = [False, False, False]
                fs.stage = 0
                fs.hold = list(q[fi])
                fs.status = ObjectStatus.MOVING
            else:
                self._start_opening_finger(fi, position)

    def start_opening(self, position: int) -> None:
        for fi in range(3):
            self._start_opening_finger(fi, position)

    def _start_opening_finger(self, fi: int, position: int) -> None:
        fs = self.state.fingers[fi]
        fs.closing, fs.opening, fs.locked = False, True, False
        fs.stage = 3
        fs.open_goal = free_configuration(position_to_progress(position))
        fs.hold = list(self.joint_positions()[fi])
        fs.still_steps = fs.active_steps = 0
        fs.best_err, fs.stuck_steps = float("inf"), 0
        fs.status = ObjectStatus.MOVING

    def hold_all(self, q: list[list[float]]) -> None:
        cmds = {}
        for fi, js in enumerate(self._finger_joints):
            for k, j in enumerate(js):
                cmds[j] = (_POS, float(q[fi][k]), OPEN_TORQUE[k])
        self._send(cmds)

    def _send(self, cmds: dict[int, tuple[int, float, float]]) -> None:
        """Sends the joint commands that differ from what was last sent, grouped by control mode."""
        vel_j, vel_t, vel_f, pos_j, pos_t, pos_f = [], [], [], [], [], []
        sent = self._sent
        for j, cmd in cmds.items():
            if sent.get(j) == cmd:
                continue
            sent[j] = cmd
            if cmd[0] == _VEL:
                vel_j.append(j)
                vel_t.append(cmd[1])
                vel_f.append(cmd[2])
            else:
                pos_j.append(j)
                pos_t.append(cmd[1])
                pos_f.append(cmd[2])
        if vel_j:
            self._set_array(self._bid, vel_j, _VEL, targetVelocities=vel_t, forces=vel_f)
        if pos_j:
            self._set_array(self._bid, pos_j, _POS, targetPositions=pos_t, forces=pos_f,
                            positionGains=[0.2] * len(pos_j), velocityGains=[1.0] * len(pos_j))

    def _send_scissor(self, angle: float) -> None:
        self._send({self._scissor_joints[0]: (_POS, float(angle), SCISSOR_TORQUE),
                    self._scissor_joints[1]: (_POS, float(-angle), SCISSOR_TORQUE)})

    def _control(self) -> None:
        """Pre-step callback (once per control tick): scissor ramp, activation/mode-change timing, finger
        stages. While a finger closes, :meth:`_control_closing` also runs before each later physics sub-step
        of the tick, so the closing runs at the physics rate."""
        s = self.state
        init = s.init
        if init is InitStatus.RESET:
            self.world.sub_step_while(self._control_closing, False)
            return
        if init is InitStatus.ACTIVATING or init is InitStatus.MODE_CHANGE:
            now = self.world.time
            span = max(s.busy_until - s.busy_from, 1e-9)
            a = min(max((now - s.busy_from) / span, 0.0), 1.0)
            self._send_scissor(s.scissor_from + a * (s.scissor_to - s.scissor_from))
            if now >= s.busy_until - 1e-9:
                s.init = InitStatus.READY
                if s.pending is not None:
                    pending, s.pending = s.pending, None
                    self.start_go_to(*pending)
        fingers = s.fingers
        f0, f1, f2 = fingers
        if f0.locked or f1.locked or f2.locked:
            self._watch_stopped()
        if not (f0.closing or f0.opening or f1.closing or f1.opening or f2.closing or f2.opening):
            self.world.sub_step_while(self._control_closing, False)
            return
        self._drive_fingers(opening=True)
        self.world.sub_step_while(self._control_closing, f0.closing or f1.closing or f2.closing)

    def _control_closing(self) -> None:
        """Sub-step callback while a finger closes: its stages at the physics rate, so a phalanx hands over to
        the next on the physics step its contact, stall or end-stop shows (a tick later would drive it into
        the object for another sub-step: 47 N instead of 40 N peaks on the box, and distals 0.025 rad past
        their end-stops at 2 sub-steps)."""
        s = self.state
        fingers = s.fingers
        if s.init is InitStatus.RESET or not (fingers[0].closing or fingers[1].closing or fingers[2].closing):
            return
        self._drive_fingers(opening=False)

    def _drive_fingers(self, *, opening: bool) -> None:
        """One stage step of every closing finger, and with ``opening`` of every opening one (the opening runs
        once per tick, the closing at every physics step), from this physics step's joint states."""
        fingers = self.state.fingers
        st = self._get_joints(self._bid, self._all_joints)
        touching = self._touching() if (fingers[0].closing or fingers[1].closing or fingers[2].closing) else None
        scale = torque_scale(self.state.force)
        rates = joint_rates(self.state.speed)
        dt = self.world.dt
        cmds: dict[int, tuple[int, float, float]] = {}
        for fi, fs in enumerate(fingers):
            if not (fs.closing or (opening and fs.opening)):
                continue
            a, b, c = st[3 * fi], st[3 * fi + 1], st[3 * fi + 2]
            q = [a[0], b[0], c[0]]
            dq = [a[1], b[1], c[1]]
            if fs.closing:
                assert touching is not None
                self._close_finger(fi, fs, self._finger_joints[fi], q, dq, touching[fi], scale, rates, cmds)
            else:
                self._open_finger(fs, self._finger_joints[fi], q, dq, open_rate(self.state.speed), dt, cmds)
        self._send(cmds)

    def _touching(self) -> list[list[bool]]:
        """Per finger, per phalanx (the pad counts as the distal): touching a non-gripper body."""
        out = [[False, False, False], [False, False, False], [False, False, False]]
        bid = self._bid
        ph = self._phalanx_of
        for c in self.world.contacts(bid):
            if c[2] == bid or c[9] < CONTACT_FORCE:
                continue
            hit = ph.get(c[3])
            if hit is not None:
                out[hit[0]][hit[1]] = True
        return out

    def _close_finger(self, fi: int, fs: FingerState, js: tuple[int, int, int], q: list[float], dq: list[float],
                      touch: list[bool], scale: float, rates: tuple[float, float, float],
                      cmds: dict[int, tuple[int, float, float]]) -> None:
        """One physics step of a closing finger: the staged hand-over, the finger's one motor shared among
        the phalanges it drives, and the stop once the finger's progress stalls (module docstring)."""
        limits = _LIMITS
        u = progress(q[0], q[1], q[2])
        if fs.target_u < TRAVEL - 1e-6 and u >= fs.target_u:
            # reached a partial request: hold here
            fs.closing = False
            fs.stage = 3
            fs.status = ObjectStatus.AT_REQUEST
            for k, j in enumerate(js):
                cmds[j] = (_POS, q[k], MAX_TORQUE[k] * scale)
            return
        k = fs.stage
        if k < 3:
            fs.active_steps += 1
            fs.still_steps = fs.still_steps + 1 if abs(dq[k]) < STALL_RATE else 0
            hit_limit = q[k] >= limits[k] - LIMIT_EPS
            touched = any(touch[k:])
            stalled = fs.active_steps >= MIN_ACTIVE_STEPS and fs.still_steps >= STALL_STEPS
            if hit_limit or touched or stalled:
                fs.at_limit[k] = hit_limit
                fs.squeeze[k] = not hit_limit
                fs.hold[k] = limits[k] if hit_limit else q[k]
                fs.stage = k = k + 1
                fs.active_steps = fs.still_steps = 0
                for later in range(k, 3):
                    fs.hold[later] = q[later]
        # the squeezers: phalanges that handed over on a contact or a stall and are not at their end-stop
        squeezers = []
        for i in range(min(k, 3)):
            if fs.at_limit[i] or q[i] >= limits[i] - LIMIT_EPS:
                fs.at_limit[i] = True
            elif fs.squeeze[i]:
                squeezers.append(i)
        if k == 3:
            # every stage done: the motor drives the squeezers until its current limit stops it: the finger's
            # progress gains less than STOP_SHARE of what the motor's speed would give over STOP_WINDOW_S (the
            # load holds the motor back), then the finger stops
            fs.active_steps += 1
            if fs.active_steps == 1 or u > fs.best_u + STOP_SHARE * rates[0] * STOP_WINDOW_S:
                fs.best_u, fs.still_steps = u, 0
            else:
                fs.still_steps += 1
            if not squeezers or fs.still_steps >= self._stop_steps:
                self._stop_finger(fs, js, q, touch, cmds)
                return
        # one motor per finger: the phalanges it drives share its speed (each squeezer at most 1/n of its own
        # rate, the active phalanx what the squeezers' measured motion leaves, never below 1/n)
        n = len(squeezers) + (1 if k < 3 else 0)
        used = 0.0
        for i in squeezers:
            used += min(abs(dq[i]) / rates[i], 1.0 / n)
        for i, j in enumerate(js):
            torque = MAX_TORQUE[i] * scale
            if i == k:
                cmds[j] = (_VEL, rates[i] * max(1.0 - used, 1.0 / n), torque)
            elif i < k:
                if fs.at_limit[i]:
                    cmds[j] = (_POS, limits[i], torque)  # software end-stop
                elif fs.squeeze[i]:
                    if q[i] > fs.hold[i]:
                        fs.hold[i] = q[i]
                    if q[i] < fs.hold[i] - RATCHET_RAD:  # the drive is not back-driven: held where it got to
                        cmds[j] = (_POS, fs.hold[i], LOCK_TORQUE[i])
                    else:
                        cmds[j] = (_VEL, rates[i] / n, torque)
                else:
                    cmds[j] = (_POS, fs.hold[i], torque)
            elif i == 2 and k == 0:
                cmds[j] = (_POS, max(-q[0] - q[1], J3_LIMITS[0]), HOLD_TORQUE)  # distal parallel
            else:
                cmds[j] = (_POS, fs.hold[i], HOLD_TORQUE)

    def _stop_finger(self, fs: FingerState, js: tuple[int, int, int], q: list[float], touch: list[bool],
                     cmds: dict[int, tuple[int, float, float]]) -> None:
        """The load holds the finger's motor back: the finger stops and its drive holds every joint where it is
        (with :data:`LOCK_TORQUE`), so a creeping object relaxes the force instead of being followed in (module
        docstring)."""
        fs.closing = False
        fs.locked = True
        fs.lost_ticks = 0
        squeezing = any(fs.squeeze[i] and not fs.at_limit[i] for i in range(3))
        fs.status = ObjectStatus.CONTACT_CLOSING if any(touch) or squeezing else ObjectStatus.AT_REQUEST
        limits = _LIMITS
        for i, j in enumerate(js):
            fs.hold[i] = limits[i] if fs.at_limit[i] else q[i]
            cmds[j] = (_POS, fs.hold[i], LOCK_TORQUE[i])

    def _watch_stopped(self) -> None:
        """Per control tick while a finger is stopped on contact: a finger none of whose links has touched
        anything for :data:`LOST_S` lost its object (it slipped out, or was taken away) and closes again, every
        phalanx not at its end-stop driven by the shared motor, as the 3F goes on towards its requested position
        once nothing blocks it. A finger that still touches its object stays stopped however far the force
        relaxes: the creep of a soft object shows as a falling force, not as fingers following it in."""
        fingers = self.state.fingers
        touching = None
        for fi, fs in enumerate(fingers):
            if not fs.locked or fs.status is not ObjectStatus.CONTACT_CLOSING:
                continue
            if touching is None:
                touching = self._touching()
            if any(touching[fi]):
                fs.lost_ticks = 0
                continue
            fs.lost_ticks += 1
            if fs.lost_ticks >= self._ticks.lost:  # (the stage is already 3: a finger stops with every stage done)
                fs.locked = False
                fs.closing = True
                fs.squeeze = [not lim for lim in fs.at_limit]
                fs.active_steps = fs.still_steps = 0
                fs.status = ObjectStatus.MOVING

    def _open_finger(self, fs: FingerState, js: tuple[int, int, int], q: list[float], dq: list[float],
                     rate: float, dt: float, cmds: dict[int, tuple[int, float, float]]) -> None:
        step = rate * dt
        done = True
        for i, j in enumerate(js):
            goal = fs.open_goal[i]
            cur = fs.hold[i]
            # (cur + step * sign(goal - cur), without numpy: the same number)
            nxt = goal if abs(goal - cur) <= step else (cur + step if goal > cur else cur - step)
            nxt = float(nxt)
            fs.hold[i] = nxt
            cmds[j] = (_POS, nxt, OPEN_TORQUE[i])
            if abs(q[i] - goal) > AT_TARGET_RAD:
                done = False
        if done:
            fs.opening = False
            fs.status = ObjectStatus.AT_REQUEST
            return
        fs.active_steps += 1
        # (the three joints written out: this runs every tick of an opening, for every finger)
        moving = abs(dq[0]) > STALL_RATE or abs(dq[1]) > STALL_RATE or abs(dq[2]) > STALL_RATE
        fs.still_steps = 0 if moving else fs.still_steps + 1
        g, h = fs.open_goal, fs.hold
        err = max(abs(q[0] - g[0]), abs(q[1] - g[1]), abs(q[2] - g[2]))
        if err < fs.best_err - OPEN_PROGRESS_RAD:
            fs.best_err, fs.stuck_steps = err, 0
        else:
            fs.stuck_steps += 1
        ramp_done = h[0] == g[0] and h[1] == g[1] and h[2] == g[2]
        ticks = self._ticks
        stalled = fs.active_steps > ticks.open_min_active and fs.still_steps >= ticks.open_stall
        if ramp_done and (stalled or fs.stuck_steps >= ticks.open_stuck):
            fs.opening = False
            fs.status = ObjectStatus.CONTACT_OPENING

    # --- save / restore ------------------------------------------------------------------------------------
    def _snapshot(self) -> tuple[GripperState, dict[int, tuple[int, float, float]]]:
        return copy.deepcopy(self.state), dict(self._sent)

    def _restore(self, snap: tuple[GripperState, dict[int, tuple[int, float, float]]]) -> None:
        self.state = copy.deepcopy(snap[0])
        # restoreState does not restore motor commands: resend everything from the snapshot
        cmds = dict(snap[1])
        self._sent.clear()
        self._send(cmds)

