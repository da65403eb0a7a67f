"""Dubins paths: they end where asked, are never shorter than the straight line, never turn
tighter than the radius, and the six words find the known shortest path."""

from __future__ import annotations

import math

import numpy as np

from fleetplan.timing.dubins import all_paths, polyline_length, shortest_path


def _poses(n, seed):
    rng = np.random.default_rng(seed)
    return [((rng.uniform(-80, 80), rng.uniform(-80, 80), rng.uniform(-4, 4)),
             (rng.uniform(-80, 80), rng.uniform(-80, 80), rng.uniform(-4, 4))) for _ in range(n)]


def test_every_path_ends_at_the_goal_pose():
    for a, b in _poses(300, 1):
        p = shortest_path(a, b, 8.0)
        x, y, th = p.end_pose()
        assert math.hypot(x - b[0], y - b[1]) < 1e-6
        assert abs(math.remainder(th - b[2], 2 * math.pi)) < 1e-6


def test_path_is_no_shorter_than_the_straight_line_and_polyline_matches_arc_length():
    for a, b in _poses(200, 2):
        p = shortest_path(a, b, 8.0)
        assert p.length_m >= math.hypot(b[0] - a[0], b[1] - a[1]) - 1e-9
        # chords of 5-degree arcs are within 0.04 % of the arc
        assert abs(polyline_length(p.polyline(5.0)) - p.length_m) <= 4e-4 * p.length_m + 1e-9


def test_turns_are_never_tighter_than_the_radius():
    for a, b in _poses(100, 3):
        poses, lengths, sides = shortest_path(a, b, 8.0).samples(15.0)
        turn = np.abs(np.diff(np.unwrap(poses[:, 2])))
        curving = sides != 0
        # heading change per metre on an arc is 1/R; on straights zero
        assert np.all(turn[curving] / lengths[curving] <= 1 / 8.0 + 1e-9)
        assert np.all(turn[~curving] < 1e-9)


def test_u_turn_onto_a_lane_two_radii_away_is_a_half_circle():
    # start heading north; end 16 m east heading south: the shortest is one half circle of R = 8
    p = shortest_path((0.0, 0.0, 0.0), (0.0, 16.0, math.pi), 8.0)
    assert math.isclose(p.length_m, math.pi * 8.0, rel_tol=1e-9)


def test_all_paths_lists_candidates_shortest_first():
    cands = all_paths((0.0, 0.0, 0.0), (50.0, 30.0, 2.0), 8.0)
    assert len(cands) >= 2
    assert all(x.length_m <= y.length_m for x, y in zip(cands, cands[1:]))
