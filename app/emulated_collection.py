"""The rehearsal of the collection on the devices: ``gws-collect --emulated --config config.emulated.yaml``.

The real collection (:mod:`gws.app.real_collection`, the same code that runs on the robot) on the real
drivers of the config's ``sim_*`` device types (the Robotiq 3F over Modbus TCP, the OptoForce DAQs on ptys)
talking to emulators of the devices, with the simulator as the physical world, the session's judge the
observable lift test (not the simulator's truth), and a scripted operator that puts each object into the
simulated box at a random pose when asked. Only this harness imports the simulator. At every ``after``
event it notes the simulator's own label (the object risen ``grasp.success_height``, touching the hand
only), so the rehearsal can say how often the lift test's labels agree with the truth.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gws.app.config import Config
from gws.app.operator import ObjectToPlace, ScriptedOperator
from gws.app.wiring import Session, SimSession


class EmulatedWorld:
    """The simulated world behind the emulated devices, and the operator's hands in it."""

    def __init__(self, cfg: Config, seed: int, objects: str | None = None) -> None:
        self.cfg = cfg
        self.sim = SimSession(cfg, gui=False, seed=seed, objects=objects or cfg.collect.set1.objects)
        stability = cfg.policy.stability
        check = stability.check() if getattr(stability, "type", "") == "lift_test" else None
        self.session = Session(self.sim.robot, check)
        """What the collection gets: the robot and the observable lift test as its judge."""
        self.rng = np.random.default_rng([int(seed), 0x0E])
        self.truth: list[bool] = []
        """The simulator's label at each lifted grasp's end of the hold, in order."""
        self.names = [o.name for o in self.sim.object_set.objects]

    def place(self, obj: ObjectToPlace) -> None:
        """The operator's hands: the object into the box at a random pose (the one there before taken out)."""
        if obj.name not in self.names:
            raise ValueError(f"{obj.name}: not an object of the simulated set {self.sim.object_set.name} "
                             f"({', '.join(self.names)})")
        self.sim.begin_episode(self.names.index(obj.name), self.rng)

    def on_event(self, name: str) -> None:
        if name == "after":
            self.truth.append(bool(self.sim.world.object_lifted(self.cfg.grasp.success_height)))

    def operator(self, **kwargs: Any) -> ScriptedOperator:
        return ScriptedOperator(self.place, **kwargs)

    @property
    def gripper_emulation(self) -> Any:
        """The Robotiq emulator (``server.stop()`` stops it: a fault drill)."""
        return self.sim.robot.extras["robotiq_emulation"]
