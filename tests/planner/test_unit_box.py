"""The unit box transform equals the `cma` package's BoundTransform([0, 1]) bit for bit (the package
is the oracle), both ways, from the box's interior to genotypes periods away."""

from __future__ import annotations

import numpy as np
import pytest
from cma.boundary_handler import BoundTransform

from planner import unit_box


def _bits(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=float).view(np.int64)


@pytest.mark.parametrize("scale", [0.01, 0.1, 0.5, 1.0, 3.0, 1e3, 1e9])
def test_to_unit_is_cmas_repair_bit_for_bit(scale):
    g = np.random.default_rng(7).normal(0.5, scale, (40, 12, 18))
    ours = unit_box.to_unit(g)
    theirs = BoundTransform([0.0, 1.0]).repair(g.ravel().copy()).reshape(g.shape)
    assert np.array_equal(_bits(ours), _bits(theirs))
    assert ours.min() >= 0.0 and ours.max() <= 1.0


def test_to_unit_edges_and_caller_array_untouched():
    g = np.array([-0.6, -0.05, 0.05, 0.95, 1.05, 1.6, -1e300, 1e300, 0.5, -0.0, np.nextafter(-0.6, -1)])
    kept = g.copy()
    assert np.array_equal(_bits(unit_box.to_unit(g)), _bits(BoundTransform([0.0, 1.0]).repair(g.copy())))
    assert np.array_equal(_bits(g), _bits(kept))


def test_to_genotype_is_cmas_inverse_bit_for_bit():
    rng = np.random.default_rng(11)
    u = np.concatenate(
        [rng.random(5000), rng.random(5000) * 0.06, 1 - rng.random(5000) * 0.06, [0.0, 1.0, 0.05, 0.95, 5e-324]]
    )
    ours = unit_box.to_genotype(u.reshape(-1, 5))
    theirs = BoundTransform([0.0, 1.0]).inverse(u.copy())
    assert ours.shape == (u.size // 5, 5)
    assert np.array_equal(_bits(ours.ravel()), _bits(theirs))
    assert np.array_equal(unit_box.to_unit(ours).ravel(), BoundTransform([0.0, 1.0]).repair(theirs.copy()))


def test_to_genotype_refuses_points_outside_the_box():
    with pytest.raises(ValueError, match="outside the unit box"):
        unit_box.to_genotype(np.array([0.5, 1.0 + 1e-12]))
