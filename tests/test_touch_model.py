"""The filter and its measurement models meet only at the TouchModel interface: the filter's module names no
concrete model and switches on no type, every shipped model offers the whole interface, and a model written
here, outside gws, runs in the filter (its likelihood weighs, its shapes follow the particles, its sensor
resetting injects)."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

import gws.planners.measurement as measurement
import gws.planners.particle_filter as particle_filter
from gws.planners.measurement.disk import DiskModel
from gws.planners.measurement.ellipse import EllipseModel
from gws.planners.measurement.model import Injection, ShapeState, TouchModel
from gws.planners.measurement.occupancy import MeasurementModel
from gws.planners.particle_filter import ParticleFilter
from gws.planners.touch_observations import ScanResult

CENTER = (0.70, 0.0)
SIZE = (0.40, 0.30)
FloatArray = npt.NDArray[np.float32]
SHARED = ("model", "geometry")
"""The package's modules that are no model: the interface and the shared geometry."""


def _model_modules() -> list[str]:
    return [f"{measurement.__name__}.{m.name}" for m in pkgutil.iter_modules(measurement.__path__)
            if m.name not in SHARED]


def _concrete_models() -> set[str]:
    names = set()
    for name in _model_modules():
        module = importlib.import_module(name)
        names |= {n for n, c in inspect.getmembers(module, inspect.isclass) if c.__module__ == name}
    return names


def test_the_filter_module_names_no_concrete_model() -> None:
    concrete = _concrete_models()
    assert {"MeasurementModel", "DiskModel", "EllipseModel", "Sensor"} <= concrete
    tree = ast.parse(Path(particle_filter.__file__).read_text())
    imported, named, switches = set(), set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            imported.add(node.module or "")
            named |= {a.name for a in node.names}
        elif isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
        elif isinstance(node, ast.Name):
            named.add(node.id)
        elif isinstance(node, ast.Attribute):
            named.add(node.attr)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("isinstance", "type"):
            switches.append(ast.unparse(node))
    assert not imported & set(_model_modules())
    assert not named & concrete
    assert switches == ["isinstance(rng, np.random.Generator)"]  # the seed argument, nothing of the model


@pytest.mark.parametrize("model", [MeasurementModel(), DiskModel(), EllipseModel()], ids=lambda m: type(m).__name__)
def test_every_shipped_model_offers_the_whole_interface(model: TouchModel) -> None:
    wanted = {n for n, _ in inspect.getmembers(TouchModel, inspect.isfunction) if not n.startswith("_")}
    assert wanted == {"prior", "jitter", "measure", "sensor_reset", "predicted_touches", "radii", "ellipses"}
    for name in wanted:
        assert inspect.signature(getattr(model, name)).parameters.keys() == \
            inspect.signature(getattr(TouchModel, name)).parameters.keys() - {"self"}, name


class Halves:
    """A model of our own: the right half of the scan's start weighs ``right`` times the left, each particle
    carries a tag (its index at the start) as its shape, and a contact injects one particle at ``at``."""

    def __init__(self, right: float = 4.0, at: tuple[float, float] = (0.6, 0.05)) -> None:
        self.right, self.at = right, at
        self.calls: list[str] = []

    def prior(self, n: int, rng: np.random.Generator) -> ShapeState:
        return (np.arange(n, dtype=np.float32),)

    def jitter(self, state: ShapeState, rng: np.random.Generator) -> ShapeState:
        self.calls.append("jitter")
        return state

    def measure(self, xy: FloatArray, state: ShapeState, scan: ScanResult, lo: FloatArray, hi: FloatArray,
                ) -> tuple[FloatArray, FloatArray | None]:
        self.calls.append("measure")
        return np.where(xy[0] > scan.start[0], np.float32(self.right), np.float32(1.0)).astype(np.float32), None

    def sensor_reset(self, scan: ScanResult, prior: FloatArray, factor: FloatArray, lo: FloatArray,
                     hi: FloatArray, rng: np.random.Generator) -> Injection | None:
        if scan.contact is None:
            return None
        return Injection(0.5, np.array([self.at], np.float32), (np.array([-1.0], np.float32),))

    def predicted_touches(self, particles: FloatArray, state: ShapeState, starts: FloatArray, ends: FloatArray,
                          ) -> tuple[npt.NDArray[np.int8], FloatArray]:
        travel = np.broadcast_to(state[0][:, None], (particles.shape[0], starts.shape[0])).astype(np.float32)
        return np.zeros(travel.shape, np.int8), travel

    def radii(self, state: ShapeState) -> FloatArray:
        return state[0]

    def ellipses(self, state: ShapeState) -> None:
        return None


def test_a_model_of_our_own_runs_in_the_filter() -> None:
    n = 1000
    model = Halves()
    pf = ParticleFilter(CENTER, SIZE, n, motion_sigma=0.0, model=model, rng=0)
    xy0 = pf.particles.copy()
    assert np.array_equal(pf.radii, np.arange(n))
    free = ScanResult((0.7, -0.1), (0.7, 0.1))
    right = xy0[:, 0] > 0.7
    # the weights follow its likelihood: x4 on the right, normalised
    factor = pf.weigh(free)
    assert np.array_equal(factor, np.where(right, 4.0, 1.0).astype(np.float32))
    w = pf.weights
    assert float(w.sum(dtype=np.float64)) == pytest.approx(1.0, abs=1e-6)
    assert np.allclose(w[right], 4.0 / (4.0 * right.sum() + (~right).sum()), rtol=1e-6)
    assert np.allclose(w[~right], 1.0 / (4.0 * right.sum() + (~right).sum()), rtol=1e-6)
    # an update: its motion step, its measurement, then resampling carries its shapes with the positions
    pf = ParticleFilter(CENTER, SIZE, n, motion_sigma=0.0, model=model, rng=0)
    model.calls.clear()
    pf.update(free)
    assert model.calls == ["jitter", "measure"]
    tags = pf.radii.astype(int)
    assert np.array_equal(pf.particles, xy0[tags])
    copies = np.bincount(tags, minlength=n)
    expected = n * np.where(right, 4.0, 1.0) / (4.0 * right.sum() + (~right).sum())
    assert np.all(np.abs(copies - expected) < 1.0)  # systematic resampling: floor or ceil of n w_i
    assert pf.shapes is None and pf.shape_estimate() is None and pf.injected == 0
    # its sensor resetting: half the mass to the one particle it injects, with its own shape
    pf.update(ScanResult((0.6, -0.1), (0.6, 0.1), (0.6, 0.0)))
    drawn = pf.radii == -1.0
    assert pf.injected == 1 and abs(int(drawn.sum()) - n // 2) <= 1
    assert np.all(pf.particles[drawn] == np.float32(model.at))
    # the planner's predictions see the particles' own shapes, all of them or a subset
    starts, ends = np.array([[0.6, 0.0]], np.float32), np.array([[0.8, 0.0]], np.float32)
    idx = np.array([0, 5, 7])
    sensor, travel = pf.predicted_touches(idx, starts, ends)
    assert sensor.shape == (3, 1) and np.array_equal(travel[:, 0], pf.radii[idx])


def test_set_belief_takes_the_models_shapes() -> None:
    pf = ParticleFilter(CENTER, SIZE, 10, model=EllipseModel(), rng=0)
    a, k, yaw = np.full(3, 0.05), np.full(3, 0.5), np.full(3, 0.25)
    pf.set_belief([[0.7, 0.0], [0.6, 0.1], [0.8, -0.1]], state=(a, k, yaw))
    got = pf.shapes
    assert got is not None and pf.n_particles == 3
    assert np.allclose(got[0], 0.05) and np.allclose(got[1], 0.025) and np.allclose(got[2], 0.25)
    with pytest.raises(ValueError, match="shape state"):
        pf.set_belief([[0.7, 0.0]], state=(a, k, yaw))
