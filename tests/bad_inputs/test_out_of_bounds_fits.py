"""A cuboid fit beyond the wire's physical bounds is no fit (a miss), not an exception that
fails the whole sampling command."""

import math

import pytest

from drivers.perception.cuboid_types import SupportPlane, make_cuboid

PLANE = SupportPlane.from_camera_pose(height_m=0.6, pitch_rad=math.radians(20))


def _fit(dims_ab_m, height_m):
    return make_cuboid("box", PLANE, (0.0, 1.0), dims_ab_m, 0.3, height_m, "cam", 1.0, "depth")


def test_a_fit_within_bounds_is_returned():
    fit = _fit((0.2, 0.1), 0.1)
    assert fit is not None and fit.estimate.length_m == pytest.approx(0.2)


@pytest.mark.parametrize(
    "dims,height", [((11.0, 0.1), 0.1), ((0.2, 0.1), math.nan), ((math.inf, 0.1), 0.1), ((0.2, 0.1), 0.0)]
)
def test_a_fit_beyond_the_bounds_is_none(dims, height):
    assert _fit(dims, height) is None
