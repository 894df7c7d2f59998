"""The touch-localization filter's measurement models, one module each, behind one interface.

* :mod:`.model`: :class:`~gws.planners.measurement.model.TouchModel`, what the particle filter asks of a
  model (and the per-particle shape state it carries for it);
* :mod:`.occupancy`: the paper's occupancy bands, a particle a point;
* :mod:`.disk`: object disks felt by the hand's sensors, the geometric models' rules;
* :mod:`.ellipse`: object ellipses, the disk's rules with an elongated shape (the default);
* :mod:`.geometry`: the scan-line geometry they share.

docs/localization.md describes each model.
"""

from __future__ import annotations

from gws.planners.measurement.model import TouchModel
from gws.planners.measurement.occupancy import MeasurementModel


def default_model() -> TouchModel:
    """The particle filter's model when it is given none: the paper's occupancy model, our defaults."""
    return MeasurementModel()
