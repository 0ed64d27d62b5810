"""Arclength of the nearest point on a polyline: exact cases, any array layout."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skfsi.geometry import cap, polyline_arclength

#: An L-shaped polyline: (0, 0) -> (0, 1) -> (2, 1); arclengths 0, 1, 3 at its vertices.
L_SHAPE = np.array([[0.0, 0.0], [0.0, 1.0], [2.0, 1.0]])


def test_points_on_and_off_the_polyline_get_their_projection_s_arclength():
    q = np.array(
        [
            [0.0, 0.25],  # on the first segment
            [1.5, 1.0],  # on the second
            [-0.3, 0.5],  # off the first: its foot (0, 0.5)
            [1.0, 1.4],  # above the second: its foot (1, 1)
            [0.0, -2.0],  # before the start: clamped to it
            [5.0, 1.0],  # past the end: clamped to it
            [0.4, 0.7],  # nearer the second segment (0.3) than the first (0.4)
        ]
    )
    s = polyline_arclength(L_SHAPE, q)
    assert s == pytest.approx([0.25, 2.5, 0.5, 2.0, 0.0, 3.0, 1.4], abs=1e-15)


def test_a_cap_s_sampled_points_get_the_chord_arclength():
    c = cap(1.0, math.radians(60), n=50)
    s = c.locate(c.points[::7])
    assert s == pytest.approx(c.arclengths[::7], abs=1e-14)


def test_readonly_fortran_and_list_inputs_give_the_same():
    q = np.array([[0.4, 0.7], [1.0, 1.4], [-0.3, 0.5]])
    ref = polyline_arclength(L_SHAPE, q)
    ro = L_SHAPE.copy()
    ro.setflags(write=False)
    fq = np.asfortranarray(q)
    for pts, qq in ((ro, fq), (L_SHAPE.tolist(), q.tolist()), (L_SHAPE.astype(np.float32), q)):
        assert np.array_equal(polyline_arclength(pts, qq), ref)
