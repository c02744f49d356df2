"""The Gilbert tessellation: invariants, an independent brute-force growth, statistics."""

from __future__ import annotations

import numpy as np
import pytest

from crackvision.errors import ParameterError
from crackvision.metrics import compute_metrics
from sim.gilbert import gilbert_cracks, gilbert_tessellation


def _brute_force_lengths(seeds: np.ndarray, directions: np.ndarray, L: float) -> np.ndarray:
    """(M, 2) half-crack lengths by the naive O(M²)-per-event growth (an independent construction).

    Repeatedly takes the earliest event among all pairs of half-cracks and all
    box exits, checking presence against the lengths fixed so far.
    """
    M = len(seeds)
    p = np.repeat(seeds, 2, axis=0)
    v = np.repeat(directions, 2, axis=0) * np.tile([1.0, -1.0], M)[:, None]
    crack = np.repeat(np.arange(M), 2)
    final = np.full(2 * M, np.inf)
    box = np.empty(2 * M)
    for h in range(2 * M):
        ts = []
        for ax in range(2):
            if v[h, ax] > 0:
                ts.append((L - p[h, ax]) / v[h, ax])
            elif v[h, ax] < 0:
                ts.append(-p[h, ax] / v[h, ax])
        box[h] = min(ts)
    while np.isinf(final).any():
        best = (np.inf, -1)
        for h in np.flatnonzero(np.isinf(final)):
            if box[h] < best[0]:
                best = (box[h], h)
            for g in range(2 * M):
                if crack[g] == crack[h]:
                    continue
                den = v[h, 0] * v[g, 1] - v[h, 1] * v[g, 0]
                if den == 0:
                    continue
                d = p[g] - p[h]
                th = (d[0] * v[g, 1] - d[1] * v[g, 0]) / den
                tg = (d[0] * v[h, 1] - d[1] * v[h, 0]) / den
                # h stops at th if g got there first and had not stopped short of it
                if 0 < tg < th < box[h] and tg <= final[g] and th < best[0]:
                    best = (th, h)
        final[best[1]] = best[0]
    return final.reshape(M, 2)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_growth_matches_brute_force(seed):
    g = gilbert_cracks(25, size=3.0, rng=seed)
    expected = _brute_force_lengths(g["seeds"], g["directions"], 3.0)
    np.testing.assert_allclose(g["lengths"], expected, rtol=1e-12)


@pytest.mark.parametrize("seed", [0, 7])
def test_mosaic_invariants(seed):
    M, L = 150, 50.0
    m = gilbert_tessellation(M, size=L, rng=seed)
    m.validate()  # no crossing cracks, CCW cells, areas sum to the box, Euler
    assert np.isclose(m.cell_areas.sum(), L * L, rtol=1e-12)
    # one node per crack tip plus the four box corners; F = M + 1 by Euler (V - E + F = 1, E = 3M + 4)
    assert m.n_nodes == 2 * M + 4
    assert m.n_cells == M + 1
    degree = np.bincount(m.edges.ravel(), minlength=m.n_nodes)
    inside = ~m.node_on_boundary
    assert (degree[inside] == 3).all() and (m.node_cell_counts[inside] == 3).all()
    # every node off the box is a T: exactly one of its three cells sees a straight angle
    straight = np.isclose(m.corner_angles, np.pi, atol=1e-7)
    n_straight = np.bincount(m.cell_nodes, weights=straight, minlength=m.n_nodes)
    assert (n_straight[inside] == 1).all()
    # on the box: the four corners (two edges) and the tips that reached it (three edges)
    assert sorted(degree[~inside].tolist()).count(2) == 4
    assert set(degree[~inside].tolist()) <= {2, 3}


def test_tips_stop_where_the_crack_hit_was_present():
    g = gilbert_cracks(300, size=10.0, rng=3)
    seeds, u, lengths, ends, hit = g["seeds"], g["directions"], g["lengths"], g["ends"], g["stopped_on"]
    for c in range(len(seeds)):
        for side, sign in ((0, 1.0), (1, -1.0)):
            end = ends[c, side]
            assert np.allclose(end, seeds[c] + sign * lengths[c, side] * u[c], atol=1e-9)
            b = hit[c, side]
            if b < 0:
                assert np.isclose(min(end.min(), 10.0 - end.max()), 0.0, atol=1e-12)
                continue
            # the end lies on crack b, on a half that had reached it no later and stopped beyond it
            t = float(np.dot(end - seeds[b], u[b]))
            assert np.linalg.norm(seeds[b] + t * u[b] - end) < 1e-9
            half = 0 if t > 0 else 1
            assert abs(t) <= lengths[c, side] + 1e-12
            assert abs(t) <= lengths[b, half] + 1e-12


def test_interior_corner_degrees_are_those_of_a_gilbert_tessellation():
    r = compute_metrics(gilbert_tessellation(1500, size=100.0, rng=11), tau=10.0, n_boot=0, hausdorff=False)
    assert r.junctions["Y"] == 0 and r.junctions["X"] == 0
    assert 1.95 < r.n <= 2.0  # a T is a corner of two of its three cells
    assert 3.88 < r.v <= 4.0  # Euler on a mosaic of T nodes: v = 2 n up to the border
    assert abs(r.v - 2 * r.n) < 0.05


def test_rng_reproducible_and_generator_accepted():
    a = gilbert_tessellation(60, size=5.0, rng=4)
    b = gilbert_tessellation(60, size=5.0, rng=np.random.default_rng(4))
    c = gilbert_tessellation(60, size=5.0, rng=5)
    assert np.array_equal(a.nodes, b.nodes)
    assert not np.array_equal(a.nodes, c.nodes)


def test_scaled_box_gives_the_scaled_tessellation():
    small = gilbert_tessellation(80, size=1e-3, rng=9)
    large = gilbert_tessellation(80, size=1e6, rng=9)
    assert np.array_equal(small.cell_sizes, large.cell_sizes)
    np.testing.assert_allclose(small.nodes / 1e-3, large.nodes / 1e6, rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "kwargs, word",
    [({"n_seeds": 1}, "seeds (M)"), ({"n_seeds": 2.5}, "seeds (M)"), ({"size": 0.0}, "size (L)"),
     ({"size": -1.0}, "size (L)"), ({"size": float("nan")}, "size (L)")],
)
def test_invalid_parameters_are_named(kwargs, word):
    with pytest.raises(ParameterError, match=word.replace("(", r"\(").replace(")", r"\)")):
        gilbert_tessellation(**{"n_seeds": 10, "size": 1.0, **kwargs})
