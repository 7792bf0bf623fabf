"""Geometric contour error and following errors against closed-form distances."""

import itertools
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cnc_interpolator.contour import contour_error, signed_axis_errors
from cnc_interpolator.errors import ParameterError
from cnc_interpolator.geometry import Arc, Line
from cnc_interpolator.standard_parts import circle, line_at_angle

SQRT1_2 = math.sqrt(0.5)


def test_45_degree_line_with_perpendicular_offset():
    # Reference: point-line distance; offset d along the unit normal (-1, 1)/sqrt(2) gives d.
    line = line_at_angle((2.0, -1.0), 45.0, 30.0)
    s = np.linspace(0.0, 30.0, 1000)
    d = 0.012
    points = line.point_at(s) + d * np.array([-SQRT1_2, SQRT1_2])
    np.testing.assert_allclose(contour_error([line], points), d, atol=1e-12)


def test_circle_of_radius_r_plus_d():
    # Reference: distance from a point at radius R + d (or R - d) to a circle of radius R is d.
    R, d, c = 10.0, 0.003, (1.0, 2.0)
    theta = np.linspace(0.0, 2 * math.pi, 777)
    unit = np.column_stack((np.cos(theta), np.sin(theta)))
    path = [circle(c, R, start_angle_deg=90.0)]
    np.testing.assert_allclose(contour_error(path, c + (R + d) * unit), d, atol=1e-12)
    np.testing.assert_allclose(contour_error(path, c + (R - d) * unit), d, atol=1e-12)


def test_minimum_over_segments_of_a_square():
    h = 5.0
    corners = [(0.0, 0.0), (2 * h, 0.0), (2 * h, 2 * h), (0.0, 2 * h)]
    square = [Line(corners[i], corners[(i + 1) % 4]) for i in range(4)]
    points = np.array([[h, h], [h, -1.0], [2 * h + 3.0, 2 * h + 4.0], [1.0, 2.0], [0.0, 7.0]])
    # Reference: centre is h from all sides; outside a corner the corner distance (3-4-5);
    # inside, the nearest side.
    np.testing.assert_allclose(contour_error(square, points), [h, 1.0, 5.0, 1.0, 0.0], atol=1e-14)


def test_contour_error_ignores_time_but_following_error_does_not():
    line = Line((0.0, 0.0), (100.0, 0.0))
    s = np.linspace(10.0, 90.0, 50)
    reference = line.point_at(s)
    lagging = line.point_at(s - 0.7)  # measured 0.7 mm behind, still on the path
    np.testing.assert_allclose(contour_error([line], lagging), 0.0, atol=1e-12)
    np.testing.assert_allclose(
        signed_axis_errors(reference, lagging), np.tile([0.7, 0.0], (50, 1)), atol=1e-12
    )


def test_random_points_against_brute_force_polyline():
    # Reference: minimum distance to a dense sampling of each segment (over-estimates by at
    # most half the sample spacing h).
    rng = np.random.default_rng(99)
    path = [
        Line((0.0, 0.0), (10.0, 0.0)),
        Arc((10.0, 0.0), (10.0, 6.0), (10.0, 3.0), clockwise=False),
        Line((10.0, 6.0), (-2.0, 6.0)),
        Arc((-2.0, 6.0), (0.0, 0.0), (-1.0, 3.0), clockwise=True),
    ]
    dense = np.vstack([seg.point_at(np.linspace(0.0, seg.length(), 200001)) for seg in path])
    h = max(seg.length() for seg in path) / 200000
    points = rng.uniform([-8.0, -5.0], [18.0, 11.0], (300, 2))
    brute, _ = cKDTree(dense).query(points)
    exact = contour_error(path, points)
    assert np.all(exact <= brute + 1e-12)
    assert np.all(brute - exact <= h / 2 + 1e-12)


def test_input_checks():
    line = Line((0.0, 0.0), (1.0, 0.0))
    with pytest.raises(ParameterError, match="at least 1 segment"):
        contour_error([], np.zeros((3, 2)))
    with pytest.raises(ParameterError, match=r"shape \(N, 2\)"):
        contour_error([line], np.zeros((3, 3)))
    with pytest.raises(ParameterError, match="row 1"):
        contour_error([line], np.array([[0.0, 0.0], [np.nan, 0.0]]))
    with pytest.raises(ParameterError, match="must match"):
        signed_axis_errors(np.zeros((3, 2)), np.zeros((4, 2)))
    assert contour_error([line], np.zeros((0, 2))).shape == (0,)


def test_indexed_search_of_long_paths_equals_the_plain_minimum():
    # A 400-chord circle and points around it, some far away: the bounding-box search must
    # return exactly the minimum over every segment (computed here without the index).
    rng = np.random.default_rng(11)
    angles = np.linspace(0.0, 2.0 * np.pi, 401)
    ring = [Line((10 * np.cos(a), 10 * np.sin(a)), (10 * np.cos(b), 10 * np.sin(b)))
            for a, b in itertools.pairwise(angles)]
    path = [*ring, Arc((10.0, 0.0), (10.0, 0.0), (13.0, 0.0), clockwise=False)]
    theta = np.sort(rng.uniform(0, 2 * np.pi, 3000))  # consecutive points lie close
    radius = np.concatenate([10 + rng.normal(0, 0.01, 2500), rng.uniform(0, 40, 500)])
    points = np.column_stack((radius * np.cos(theta), radius * np.sin(theta)))
    plain = np.min([seg.distance(points) for seg in path], axis=0)
    np.testing.assert_array_equal(contour_error(path, points), plain)
