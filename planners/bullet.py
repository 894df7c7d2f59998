"""pybullet, loaded the one quiet way, for the layers that use it: the collision checker here and the simulator above.

Its build banner comes out when the C module is first imported (:mod:`gws.config.quiet`), so whichever module
loads it first must do so quietly. Those modules import it from here (``from gws.planners.bullet import pybullet``,
and ``BulletClient``, whose module imports pybullet too) rather than having their packages import it on the way
in: a package that only needs its option classes (``gws.sim_backend.options``, ``gws.planners.scan``), as loading
any configuration does, then loads no pybullet at all.
"""

from gws.config.quiet import import_quietly

import_quietly("pybullet")

import pybullet  # noqa: E402 - after the quiet import, which loaded it
from pybullet_utils.bullet_client import BulletClient  # noqa: E402

__all__ = ["BulletClient", "pybullet"]
