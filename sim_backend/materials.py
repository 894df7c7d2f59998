"""The seven material classes of the paper as pybullet contact and mass parameters.

Every object in an object set names one of :data:`MATERIALS`; :func:`apply_material` writes it onto a
body with ``changeDynamics``. The classes are chosen to differ in what the fingertip sensors feel
(contact stiffness sets how fast the force rises and how high it peaks while closing,
docs/sim-physics.md#contact-parameters-and-materials) and in how they grasp (friction times mass sets slip
in the lift).

Friction: pybullet **multiplies** the lateral friction of the two bodies in contact. The values below
are the coefficient of the material against a rubber/silicone fingertip pad (the OptoForce domes are
silicone), so the gripper pads should carry ``lateralFriction = 1.0`` for the product to be that
coefficient. Against the box floor the product with the floor's own value applies.

Contact stiffness and damping are set together (pybullet ignores one without the other). Per contact
pybullet turns them into ERP = dt k / (dt k + d) and CFM = 1 / (dt k + d); at 240 Hz every pair below
keeps ERP in 0.25-0.8, i.e. stable. Where both bodies set a stiffness, Bullet combines them like
springs in series, so a soft object stays soft against a stiff pad.

Densities are bulk densities of the solid material (kg/m^3). Hollow or stuffed objects (mugs, shells,
toys) give their mass explicitly in the object set instead.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from gws.hal.types import MATERIAL_CLASSES

if TYPE_CHECKING:
    from pybullet_utils.bullet_client import BulletClient


@dataclass(frozen=True)
class Material:
    """Contact and mass parameters of one material class.

    ``lateral_friction`` is the Coulomb coefficient against a rubber pad of friction 1.0;
    ``spinning_friction`` (torsional, about the contact normal) and ``rolling_friction`` are pybullet's
    coefficients (m); ``restitution`` is multiplied with the other body's; ``contact_stiffness`` (N/m)
    and ``contact_damping`` (N s/m) make the contact compliant; ``density`` in kg/m^3."""

    name: str
    lateral_friction: float
    spinning_friction: float
    rolling_friction: float
    restitution: float
    contact_stiffness: float
    contact_damping: float
    density: float

    def __post_init__(self) -> None:
        for field_name in ("lateral_friction", "spinning_friction", "rolling_friction", "restitution",
                           "contact_stiffness", "contact_damping", "density"):
            if getattr(self, field_name) < 0:
                raise ValueError(f"material {self.name}: {field_name} must be >= 0")


# Each value: the reasoning or the source. Friction coefficients are typical handbook ranges for dry
# rubber against the material (Engineering ToolBox "Friction and friction coefficients"; rubber-on-X
# tables), moved inside their range so the classes are ordered the way a hand feels them.
METAL = Material(
    name="metal",
    lateral_friction=0.6,       # rubber on dry steel/aluminium 0.5-0.8
    spinning_friction=0.002,    # small, hard contact patch
    rolling_friction=0.0005,
    restitution=0.3,            # aluminium/steel on a hard surface bounce a little
    contact_stiffness=5e5,      # near-rigid: the pad deforms, not the part
    contact_damping=1e3,        # ERP 0.68 at 240 Hz
    density=2700.0,             # aluminium (steel 7850 would make hand-sized solids > 1 kg)
)
HARD_PLASTIC = Material(
    name="hard_plastic",
    lateral_friction=0.5,       # rubber on ABS/PP/PS 0.4-0.6
    spinning_friction=0.003,
    rolling_friction=0.001,
    restitution=0.3,
    contact_stiffness=1e5,      # E ~2 GPa but thin walls flex: softer than metal
    contact_damping=300.0,      # ERP 0.58
    density=1050.0,             # ABS 1040-1060
)
ELASTIC_PLASTIC = Material(
    name="elastic_plastic",
    lateral_friction=0.9,       # rubber on soft PVC/silicone/TPE 0.8-1.2 (grippy)
    spinning_friction=0.01,     # larger patch: the part deforms under the pad
    rolling_friction=0.003,
    restitution=0.5,            # squeeze toys, rubber balls
    contact_stiffness=1e4,      # soft-ish: ~3 mm indentation at 30 N
    contact_damping=60.0,       # ERP 0.41
    density=1150.0,             # soft PVC / silicone 1100-1250
)
STUFFED_FABRIC = Material(
    name="stuffed_fabric",
    lateral_friction=1.1,       # fabric conforms around the pad: 1.0-1.2 effective
    spinning_friction=0.03,     # wide patch resists twisting
    rolling_friction=0.01,
    restitution=0.0,            # plush does not bounce
    contact_stiffness=2e3,      # very soft: ~1.5 cm squash at 30 N (docs/sim-physics.md)
    contact_damping=25.0,       # ERP 0.25; heavily damped
    density=250.0,              # plush toy: polyester fill 20-50 plus shell/beans, ~0.05-0.1 kg per 10 cm toy
)
WOOD = Material(
    name="wood",
    lateral_friction=0.7,       # rubber on dry planed wood 0.6-0.8
    spinning_friction=0.004,
    rolling_friction=0.001,
    restitution=0.2,
    contact_stiffness=2e5,      # stiff, a little softer than metal across the grain
    contact_damping=500.0,      # ERP 0.63; wood damps well
    density=650.0,              # beech/birch 600-750, pine 500
)
GLASS = Material(
    name="glass",
    lateral_friction=0.3,       # clean dry glass can grip rubber well, but handled glass (moisture,
                                # fingerprints, dust) gives 0.2-0.5: the slippery class here
    spinning_friction=0.001,
    rolling_friction=0.0002,
    restitution=0.4,
    contact_stiffness=1e6,      # the stiffest class: sharp force rise, highest peak
    contact_damping=1e3,        # ERP 0.81
    density=2500.0,             # soda-lime glass 2400-2600
)
CERAMIC = Material(
    name="ceramic",
    lateral_friction=0.45,      # glazed ceramic on rubber 0.4-0.6: between glass and hard plastic
    spinning_friction=0.002,
    rolling_friction=0.0005,
    restitution=0.3,
    contact_stiffness=8e5,      # very stiff (E ~ 100-300 GPa), brittle
    contact_damping=1e3,        # ERP 0.77
    density=2300.0,             # stoneware/porcelain 2200-2400
)

MATERIALS: dict[str, Material] = {m.name: m for m in (
    METAL, HARD_PLASTIC, ELASTIC_PLASTIC, STUFFED_FABRIC, WOOD, GLASS, CERAMIC)}
"""The seven classes of the paper, keyed by name, in the paper's order."""

MATERIAL_NAMES: tuple[str, ...] = MATERIAL_CLASSES
"""The names of the seven classes (:data:`gws.hal.types.MATERIAL_CLASSES`); the index is the class label."""

if tuple(MATERIALS) != MATERIAL_NAMES:
    raise ImportError(f"sim_backend.materials.MATERIALS holds {', '.join(MATERIALS)}; hal.types.MATERIAL_CLASSES "
                      f"names {', '.join(MATERIAL_NAMES)}: the same classes in the same order are required")


def apply_material(client: BulletClient, body_id: int, material: Material,
                   links: Iterable[int] | None = None) -> None:
    """Writes ``material``'s contact parameters onto the base (-1) and every link of ``body_id``.

    ``links`` limits the change to those link indices (-1 is the base). Mass is not touched: the object
    layer sets it from the material's density or the object set's ``mass``."""
    targets = list(links) if links is not None else [-1, *range(client.getNumJoints(body_id))]
    for link in targets:
        client.changeDynamics(
            body_id, link,
            lateralFriction=material.lateral_friction,
            spinningFriction=material.spinning_friction,
            rollingFriction=material.rolling_friction,
            restitution=material.restitution,
            contactStiffness=material.contact_stiffness,
            contactDamping=material.contact_damping,
        )
