"""The grasping behaviour tree, built by one pure function.

::

    Episode [?]
    ├── No fault? (EternalGuard)
    │   └── Pipeline [→]
    │       ├── Scan ≤ t                      line scans, particle filter
    │       ├── Localize                      estimate = mean of the resampled particles
    │       ├── (Height by touch ≤ t)         only for policy.initial: touch: descend onto the object's top
    │       ├── InitialGrasp ≤ t              g1 from the initial policy: approach, close (no lift)
    │       ├── Up to T_max trials (FailureIsSuccess)
    │       │   └── Re-grasp loop (Retry T_max)
    │       │       └── Trial [→]
    │       │           ├── Grasp ready? [?]
    │       │           │   ├── Fresh grasp?  the current grasp has not been judged
    │       │           │   └── Adjust ≤ t    let go, g <- g + delta, approach, close
    │       │           ├── (LiftTest ≤ t)    only for an after-lift estimator: lift, hold
    │       │           ├── Encode            H = M_ENC(O), the pre-lift window
    │       │           └── Stability?        p = M_stability(H) > threshold
    │       └── LiftAndVerify ≤ t             lift (unless lifted), hold, label, put down
    └── SafeStop                              stop arm, open gripper, fail with the reason

The loop decides on the closed grasp before lifting (docs/method.md#the-closed-loop): a stable one is
lifted, an unstable one adjusted, and after T_max grasps the last is lifted whatever p said. Scan and
Localize give way to ``Oracle location`` in evaluation (``location="oracle"``: the object's true
position, an evaluation condition, never a decision input on the robot; the oracle is handed to that
leaf alone), and drop out when the initial
policy localizes the object from the camera (``policy.initial: vision``).

The root SUCCEEDS when an episode ran to its end (``/gws/success`` says whether the object was held),
and FAILS after a safe stop (``/gws/fault`` says why).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import py_trees

from gws.behaviors.base import close_blackboard_to_decisions
from gws.behaviors.decide import Encode, FreshGrasp, GraspMeasurement, Stability
from gws.behaviors.grasp import Adjust, Grasped, InitialGrasp, LiftAndVerify, LiftTest
from gws.behaviors.height import MeasureHeight
from gws.behaviors.safety import SafeStop, StageTimeout, fault_guard
from gws.behaviors.scan import Localize, Localized, OracleLocation, ScanWorkspace
from gws.hal.types import GraspPose
from gws.planners.particle_filter import ParticleFilter
from gws.planners.scan import ScanSettings
from gws.skills.decisions import (
    CameraGraspPolicy,
    HapticEncoder,
    InitialGraspPolicy,
    RegraspPolicy,
    StabilityEstimator,
)
from gws.skills.interaction import GraspConfig
from gws.skills.probe import ProbeGeometry


@dataclass(frozen=True)
class TreeParts:
    """Everything the tree is built from: configuration and decision makers, no hardware."""

    scan: ScanSettings
    make_filter: Callable[[np.random.Generator], ParticleFilter]
    box_center: tuple[float, float]
    box_size: tuple[float, float]
    floor_z: float
    probe: ProbeGeometry
    grasp: GraspConfig
    initial_policy: InitialGraspPolicy | CameraGraspPolicy
    encoder: HapticEncoder
    stability: StabilityEstimator
    regrasp: RegraspPolicy
    limits: Callable[[GraspPose], GraspPose]
    p_threshold: float
    """Stability?'s threshold, resolved (:func:`~gws.skills.decisions.stability_threshold`)."""
    max_trials: int
    scan_timeout_s: float
    grasp_timeout_s: float
    verify_s: float


@dataclass
class Leaves:
    """The leaves the tree is assembled from (real behaviours, or stubs in tests). ``scan`` and
    ``localize`` None: no localization stage (a camera policy localizes itself); ``lift_test`` None: the
    estimator decides before the lift."""

    scan: py_trees.behaviour.Behaviour | None
    localize: py_trees.behaviour.Behaviour | None
    initial: py_trees.behaviour.Behaviour
    fresh: py_trees.behaviour.Behaviour
    adjust: py_trees.behaviour.Behaviour
    encode: py_trees.behaviour.Behaviour
    stability: py_trees.behaviour.Behaviour
    lift: py_trees.behaviour.Behaviour
    safe_stop: py_trees.behaviour.Behaviour
    lift_test: py_trees.behaviour.Behaviour | None = None
    measure: py_trees.behaviour.Behaviour | None = None
    """Beyond the paper: the closed grasp folded into the belief (``policy.regrasp: belief``), else None."""
    height: py_trees.behaviour.Behaviour | None = None
    """Height by touch before the initial grasp (an initial policy that ``measures_height``), or None."""


def assemble(leaves: Leaves, *, max_trials: int, scan_timeout_s: float,
             grasp_timeout_s: float) -> py_trees.behaviour.Behaviour:
    """Composes the leaves with py_trees' composites and decorators into the episode tree."""
    ready = py_trees.composites.Selector("Grasp ready?", memory=True, children=[
        leaves.fresh, StageTimeout(leaves.adjust, grasp_timeout_s)])
    lift_test = [] if leaves.lift_test is None else [StageTimeout(leaves.lift_test, grasp_timeout_s)]
    measure = [] if leaves.measure is None else [leaves.measure]
    trial = py_trees.composites.Sequence("Trial", memory=True, children=[
        ready, *measure, *lift_test, leaves.encode, leaves.stability])
    loop = py_trees.decorators.Retry("Re-grasp loop", trial, num_failures=max_trials)
    trials = py_trees.decorators.FailureIsSuccess(f"Up to {max_trials} trials", loop)
    locate = [] if leaves.scan is None else [StageTimeout(leaves.scan, scan_timeout_s)]
    if leaves.localize is not None:
        locate.append(leaves.localize)
    if leaves.height is not None:
        locate.append(StageTimeout(leaves.height, grasp_timeout_s))
    pipeline = py_trees.composites.Sequence("Pipeline", memory=True, children=[
        *locate,
        StageTimeout(leaves.initial, grasp_timeout_s),
        trials,
        StageTimeout(leaves.lift, grasp_timeout_s),
    ])
    return py_trees.composites.Selector("Episode", memory=True, children=[
        fault_guard(pipeline), leaves.safe_stop])


LOCATIONS = ("touch", "oracle", "localized")
"""Where the tree's estimate comes from: touch (Scan, Localize), the oracle (evaluation), or the blackboard
already (``localized``: an episode resumed after its localization, :func:`gws.app.episodes.run_episode`)."""


def create_root(parts: TreeParts, *, location: str = "touch",
                oracle: Callable[[], tuple[float, float] | None] | None = None,
                grasped: bool = False) -> py_trees.behaviour.Behaviour:
    """The whole tree; safe to call with no robot (rendering, tests). ``setup(robot=, judge=, rng=)``
    hands the hardware to every behaviour. ``oracle`` (the simulator's object position) goes to the
    ``Oracle location`` leaf alone, and only with ``location="oracle"`` (its setup fails without it).
    ``grasped``: an episode resumed after its initial grasp (the initial grasp's trial on the blackboard):
    the initial stage is :class:`~gws.behaviors.grasp.Grasped`, no height by touch."""
    if location not in LOCATIONS:
        raise ValueError(f"location {location!r}: expected one of {', '.join(LOCATIONS)}")
    if oracle is not None and location != "oracle":
        raise ValueError(f"oracle= is for location='oracle' only (got location {location!r}): no other "
                         "condition may see the object's true position")
    close_blackboard_to_decisions()
    g = parts.grasp
    camera = isinstance(parts.initial_policy, CameraGraspPolicy)
    scan = localize = None
    if not camera and location == "touch":
        scan = ScanWorkspace(parts.scan, parts.make_filter, parts.box_center, parts.box_size, parts.floor_z,
                             parts.probe)
        localize = Localize()
    elif not camera and location == "localized":
        localize = Localized()
    elif not camera:
        localize = OracleLocation(oracle)
    leaves = Leaves(
        scan=scan,
        localize=localize,
        initial=Grasped() if grasped else InitialGrasp(parts.initial_policy, g, parts.limits),
        fresh=FreshGrasp(),
        adjust=Adjust(parts.regrasp, g, parts.limits),
        encode=Encode(parts.encoder),
        stability=Stability(parts.stability, parts.p_threshold, parts.max_trials),
        lift=LiftAndVerify(g, parts.verify_s),
        safe_stop=SafeStop(),
        lift_test=LiftTest(g) if getattr(parts.stability, "after_lift", False) else None,
        measure=(GraspMeasurement(parts.regrasp) if not camera and location != "oracle"
                 and callable(getattr(parts.regrasp, "measure", None)) else None),  # where a touch belief exists
        height=(MeasureHeight(parts.initial_policy, parts.probe, parts.scan, parts.floor_z)
                if not camera and not grasped and getattr(parts.initial_policy, "measures_height", False)
                else None),
    )
    return assemble(leaves, max_trials=parts.max_trials, scan_timeout_s=parts.scan_timeout_s,
                    grasp_timeout_s=parts.grasp_timeout_s)
