"""The kernel adapter: resolution from chord error, circumscribed holes, checked operations."""

import math

import numpy as np
import pytest

from vinedesign.errors import GeometryError
from vinedesign.kernel import Kernel, circumscribed_radius, segments_for, signed_area


@pytest.mark.parametrize("radius", [0.6, 1.5, 5.0, 19.0, 60.0])
@pytest.mark.parametrize("chord", [0.01, 0.05, 0.2])
def test_segments_keep_the_sagitta_within_the_chord_error(radius, chord):
    n = segments_for(radius, chord)
    assert n % 4 == 0 and n >= 8
    assert radius * (1 - math.cos(math.pi / n)) <= chord + 1e-12
    # and it is the smallest multiple of 4 that does (unless the minimum of 8 applies)
    if n > 8:
        assert radius * (1 - math.cos(math.pi / (n - 4))) > chord


def test_cylinder_volume_is_the_polygon_prism():
    k = Kernel("probe", 0.05)
    n = k.segments(10.0)
    c = k.cylinder(10.0, 7.0, step="probe")
    assert c.volume == pytest.approx(0.5 * n * 100.0 * math.sin(2 * math.pi / n) * 7.0, rel=1e-9)


def test_hole_circumscribes_the_requested_circle():
    k = Kernel("probe", 0.05)
    block = k.box((20, 20, 10), step="block", center=True)
    hole = k.hole(3.0, 20.0, step="bore", center=True)
    verts, _ = hole.arrays()
    radii = np.hypot(verts[:, 0], verts[:, 1])
    n = k.segments(3.0)
    assert radii.max() == pytest.approx(circumscribed_radius(3.0, n), rel=1e-9)
    # the polygon's apothem, the narrowest point of the printed hole, is the requested radius
    assert radii.max() * math.cos(math.pi / n) == pytest.approx(3.0, rel=1e-9)
    part = block.difference(hole, step="cut")
    assert part.genus == 1 and part.bodies == 1


def test_clockwise_outline_is_reoriented():
    k = Kernel("probe", 0.05)
    square_cw = np.array([[0, 0], [0, 5], [5, 5], [5, 0]], dtype=float)
    assert signed_area(square_cw) < 0
    assert k.extrude([square_cw], 2.0, step="cw square").volume == pytest.approx(50.0)


def test_empty_result_names_part_and_step():
    k = Kernel("bonding_arm", 0.05)
    a = k.box((1, 1, 1), step="a")
    b = k.box((3, 3, 3), step="b", center=True)
    with pytest.raises(GeometryError) as err:
        a.difference(b, step="cut slot")
    assert err.value.part == "bonding_arm" and err.value.step == "cut slot"
    assert "geometry of part 'bonding_arm' failed at step 'cut slot': the result is empty" in str(err.value)


def test_degenerate_outline_is_refused():
    k = Kernel("probe", 0.05)
    with pytest.raises(GeometryError, match="outline 0 is degenerate"):
        k.extrude([np.array([[0, 0], [1, 1], [2, 2]], dtype=float)], 1.0, step="line")


def test_genus_of_two_bodies_is_refused():
    k = Kernel("probe", 0.05)
    two = k.box((1, 1, 1), step="a").union(k.box((1, 1, 1), step="b").translate((5, 0, 0)), step="both")
    assert two.bodies == 2
    with pytest.raises(ValueError, match="2 bodies"):
        two.genus
