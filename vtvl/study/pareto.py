"""Non-dominated sets and hypervolume (minimisation everywhere).

`hypervolume` is exact: a sweep in 2-D, and in 3-D (or more) slicing along the
last objective - between consecutive values of it the dominated region is a
prism whose cross-section is the (d-1)-dimensional hypervolume of the points
below the slice (Hypervolume by Slicing Objectives, While et al. 2006).
"""
from __future__ import annotations

import math
from typing import Sequence

Point = Sequence[float]


def dominates(a: Point, b: Point) -> bool:
    """a is no worse than b everywhere and better somewhere."""
    return all(x <= y for x, y in zip(a, b)) and any(x < y for x, y in zip(a, b))


def non_dominated(points: Sequence[Point]) -> list[int]:
    """Indices of the points no other point dominates (duplicates: the first is kept), in index order.

    Finite points are swept in lexicographic order (a point can only be dominated by one before it, and
    then by one of the non-dominated points before it, dominance being transitive), so the work is the
    points times the front, not the points squared: a design map of 5,000 designs is one pass. A set with
    a non-finite point takes the pairwise definition."""
    pts = [tuple(float(x) for x in p) for p in points]
    if not all(math.isfinite(x) for p in pts for x in p):
        return _non_dominated_pairwise(pts)
    front: list[int] = []
    for i in sorted(range(len(pts)), key=lambda k: (pts[k], k)):
        p = pts[i]
        if not any(dominates(pts[j], p) or pts[j] == p for j in front):
            front.append(i)
    return sorted(front)


def _non_dominated_pairwise(points: Sequence[Point]) -> list[int]:
    keep = []
    for i, p in enumerate(points):
        if not all(map(math.isfinite, p)):
            continue
        dominated = False
        for j, q in enumerate(points):
            if j == i:
                continue
            if dominates(q, p) or (j < i and tuple(q) == tuple(p)):
                dominated = True
                break
        if not dominated:
            keep.append(i)
    return keep


def _hv2(points: list[tuple[float, float]], ref: Point) -> float:
    pts = sorted((p for p in points if p[0] < ref[0] and p[1] < ref[1]))
    area, best_y = 0.0, ref[1]
    for x, y in pts:
        if y < best_y:
            area += (ref[0] - x) * (best_y - y)
            best_y = y
    return area


def hypervolume(points: Sequence[Point], ref: Point) -> float:
    """Volume dominated by `points` and bounded by the reference point `ref`."""
    d = len(ref)
    pts = [tuple(float(c) for c in p) for p in points
           if len(p) == d and all(math.isfinite(c) for c in p) and all(c < r for c, r in zip(p, ref))]
    if not pts:
        return 0.0
    if d == 1:
        return ref[0] - min(p[0] for p in pts)
    if d == 2:
        return _hv2(pts, ref)
    # slice along the last objective
    pts.sort(key=lambda p: p[-1])
    volume = 0.0
    for k, p in enumerate(pts):
        top = pts[k + 1][-1] if k + 1 < len(pts) else ref[-1]
        depth = top - p[-1]
        if depth > 0:
            volume += depth * hypervolume([q[:-1] for q in pts[:k + 1]], ref[:-1])
    return volume


def default_reference(points: Sequence[Point]) -> list[float]:
    """The nadir of the points pushed out by 10 % of the range (1 % of |value| when the range is zero)."""
    pts = [p for p in points if all(math.isfinite(c) for c in p)]
    if not pts:
        return []
    out = []
    for k in range(len(pts[0])):
        col = [p[k] for p in pts]
        lo, hi = min(col), max(col)
        span = hi - lo if hi > lo else max(abs(hi) * 0.01, 1e-12)
        out.append(hi + 0.1 * span)
    return out
