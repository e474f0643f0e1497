"""Step 1b: the closed-contour walk with backtracking."""

import numpy as np

from skelgrasp.steps.contour import closed_contour, link_neighbours


def walk(points, available=None, link=0.012, min_points=12, extent=0.03):
    neighbours = link_neighbours(points, link_radius_m=link)
    if available is None:
        available = np.ones(len(points), dtype=bool)
    return closed_contour(points, neighbours, available, link_radius_m=link,
                          min_points=min_points, min_extent_m=extent)


def ring(n=120, radius=0.05, z=0.75, band=1, rng=None):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rows = [np.stack([(radius - 0.004 * k) * np.cos(t), (radius - 0.004 * k) * np.sin(t),
                      np.full(n, z)], axis=1) for k in range(band)]
    return np.concatenate(rows)


def test_ring_closes_and_visits_the_whole_ring():
    points = ring()
    loop, visited = walk(points)
    assert loop is not None
    assert len(loop) >= 100
    angles = np.arctan2(points[loop, 1], points[loop, 0])
    # The loop goes all the way round: it covers every 30-degree sector.
    sectors = np.unique(np.floor((angles + np.pi) / (np.pi / 6)).astype(int) % 12)
    assert len(sectors) == 12
    assert visited[loop].all()


def test_thick_band_closes_only_after_going_round():
    points = ring(n=150, band=3)
    loop, _ = walk(points)
    assert loop is not None
    angles = np.arctan2(points[loop, 1], points[loop, 0])
    assert np.ptp(np.unwrap(angles)) > 1.5 * np.pi or len(np.unique(
        np.floor((angles + np.pi) / (np.pi / 6)))) == 12


def test_start_is_the_lowest_z_point():
    points = ring()
    points[37, 2] = 0.749
    loop, _ = walk(points)
    assert loop[0] == 37


def test_open_arc_reports_no_loop_and_terminates():
    t = np.linspace(0, 1.5 * np.pi, 100)
    points = np.stack([0.05 * np.cos(t), 0.05 * np.sin(t), np.full(100, 0.75)], axis=1)
    loop, visited = walk(points)
    assert loop is None
    assert visited.all()


def test_random_noise_terminates_and_never_returns_a_short_loop():
    rng = np.random.default_rng(7)
    points = rng.uniform(-0.1, 0.1, (400, 3)) + [0, 0, 0.8]
    loop, visited = walk(points)
    if loop is not None:
        extent = np.linalg.norm(points[loop] - points[loop[0]], axis=1).max()
        assert len(loop) >= 12 and extent >= 0.03
    assert visited.any()


def test_dead_end_spur_is_backtracked():
    base = ring(n=120)
    base[0, 2] = 0.749  # the start
    # A spur leaving ring point 60 outward, 2 mm apart: nearer than the next ring point
    # (2.6 mm), so the walk enters it, dead-ends at its tip and must back out.
    direction = base[60, :2] / np.linalg.norm(base[60, :2])
    steps = 0.002 * np.arange(1, 9)[:, None]
    spur = np.concatenate([base[60, :2] + steps * direction, np.full((8, 1), 0.75)], axis=1)
    points = np.concatenate([base, spur])
    loop, visited = walk(points)
    assert loop is not None
    assert visited[120:].all()
    # The tip, farther than the link radius from the ring, was backed out of.
    tip = np.linalg.norm(spur[:, :2] - base[60, :2], axis=1) > 0.012
    assert not np.isin(np.flatnonzero(tip) + 120, loop).any()
    assert len(loop) >= 100


def test_unavailable_points_are_skipped():
    points = ring()
    available = np.ones(len(points), dtype=bool)
    available[50:60] = False  # a gap wider than the link radius
    loop, _ = walk(points, available)
    assert loop is None


def test_no_points():
    loop, visited = walk(np.zeros((0, 3)))
    assert loop is None and visited.shape == (0,)


def test_neighbours_sorted_by_distance_then_index():
    # Exactly representable coordinates: the four nearest are at exactly the same distance.
    grid = np.stack(np.meshgrid(np.arange(3) * 0.25, np.arange(3) * 0.25), -1).reshape(-1, 2)
    points = np.concatenate([grid, np.zeros((9, 1))], axis=1)
    neighbours = link_neighbours(points, link_radius_m=0.3, k=6)
    assert list(neighbours[4]) == [1, 3, 5, 7, -1, -1]


def test_neighbours_cut_among_equal_distances_keep_the_lowest_indices():
    # The centre of a 5 x 5 grid has four neighbours at 0.25 and four at 0.25 * sqrt(2);
    # asking for 6 cuts the diagonal four: the two of lowest index stay, whatever order
    # the tree found them in.
    grid = np.stack(np.meshgrid(np.arange(5) * 0.25, np.arange(5) * 0.25), -1).reshape(-1, 2)
    points = np.concatenate([grid, np.zeros((25, 1))], axis=1)
    neighbours = link_neighbours(points, link_radius_m=0.36, k=6)
    assert list(neighbours[12]) == [7, 11, 13, 17, 6, 8]
    # Exactly at the radius is outside it.
    assert list(link_neighbours(points, link_radius_m=0.25, k=6)[12]) == [-1] * 6
