"""The non-dominated set by the lexicographic sweep (vtvl.study.pareto.non_dominated) against the definition
written out pairwise here: the same indices on random sets with ties, duplicates, fronts of every size and
non-finite values, in two and three objectives."""
import math
import random

from vtvl.study.pareto import non_dominated


def by_definition(points):
    keep = []
    for i, p in enumerate(points):
        if not all(math.isfinite(x) for x in p):
            continue
        if any(j != i and ((all(a <= b for a, b in zip(q, p)) and any(a < b for a, b in zip(q, p)))
                           or (j < i and list(q) == list(p))) for j, q in enumerate(points)):
            continue
        keep.append(i)
    return keep


def test_the_sweep_is_the_definition():
    rng = random.Random(7)
    for case in range(400):
        dim = 2 + case % 2
        n = rng.randint(0, 60)
        grid = rng.choice([3, 10, None])  # coarse grids make ties and duplicates
        pts = []
        for _ in range(n):
            if grid:
                p = [rng.randrange(grid) / grid for _ in range(dim)]
            elif rng.random() < 0.5:  # along a front: many non-dominated points
                t = rng.random()
                p = [t, 1 - t] + [rng.random() for _ in range(dim - 2)]
            else:
                p = [rng.random() for _ in range(dim)]
            pts.append(p)
        if n and case % 7 == 0:
            pts[rng.randrange(n)][0] = rng.choice([math.nan, math.inf, -math.inf])
        assert non_dominated(pts) == by_definition(pts), pts


def test_a_grid_of_5000_points_and_a_front_of_500():
    pts = [[i % 71 / 70, i // 71 / 70] for i in range(5000)]
    assert non_dominated(pts) == [0]
    front = [[t / 499, 1 - t / 499] for t in range(500)]  # every point on the front: the sweep's worst case
    assert non_dominated(front) == list(range(500))
