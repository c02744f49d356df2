"""The Gilbert tessellation: invariants, an independent brute-force growth, statistics."""

from __future__ import annotations

import numpy as np
import pytest

from crackvision.errors import ParameterError
from crackvision.metrics import compute_metrics, junction_angle_histogram, junction_angles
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


@pytest.mark.parametrize("directions", ["uniform", "orthogonal"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_growth_matches_brute_force(seed, directions):
    g = gilbert_cracks(25, size=3.0, rng=seed, directions=directions)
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
     ({"size": -1.0}, "size (L)"), ({"size": float("nan")}, "size (L)"),
     ({"directions": "radial"}, "'uniform', 'orthogonal'"), ({"directions": None}, "directions")],
)
def test_invalid_parameters_are_named(kwargs, word):
    with pytest.raises(ParameterError, match=word.replace("(", r"\(").replace(")", r"\)")):
        gilbert_tessellation(**{"n_seeds": 10, "size": 1.0, **kwargs})


# Outputs of gilbert_cracks(8, size=1.0, rng=seed) on main at f1d3bcb, before the `directions`
# option existed: the stopping cracks (exact), the half lengths (repr of every float) and two
# sums over the segment coordinates. A change in the uniform rng stream would change all of them.
UNIFORM_ON_MAIN = {
    0: ([7, 4, -1, 0, -1, 3, 4, -1, 2, -1, 6, -1, -1, -1, -1, 3],
        [0.13372369343157176, 0.7795034225802894, 0.04240428171531187, 0.6852372844475959, 0.09168044001958976,
         0.3703641250632469, 0.3465394686019185, 0.44482341373644624, 0.25201349846952276, 0.5523460912421059,
         0.0757120807918385, 0.003890383057511217, 0.03824408755115, 0.2981228537396159, 0.21997874013036464,
         0.4379416148203116],
        (16, 36.710351932846194, 1123.801775174586)),
    1: ([-1, 6, -1, 0, 7, -1, -1, -1, -1, 7, -1, -1, -1, 5, 5, -1],
        [0.06639226288427902, 0.22150030257715655, 0.08979726005954682, 0.2750829856596883, 0.029337947526050387,
         0.44209764746875246, 0.5925734486094226, 0.4104268601032124, 0.027559185587026903, 0.39608163726084805,
         0.47041697753749084, 0.5481175397744417, 0.33116427651904135, 0.38393107181455177, 0.4814562875642895,
         0.3054291672873156],
        (14, 29.921238507713944, 807.9241416869719)),
    2: ([1, -1, -1, -1, -1, 1, 0, -1, -1, 7, 3, 1, 1, 4, 0, 6],
        [0.6028000793356364, 0.267185319376083, 0.10069030134742715, 0.45501979850789487, 0.43118164982920826,
         0.47127860920647746, 0.25786874334794624, 0.05972881426494743, 0.41590179670420435, 0.33183027085209205,
         0.3457035940572621, 0.2875972870527927, 0.6048702136847355, 0.48696374529070224, 0.385913241722348,
         0.051505951763810245],
        (18, 32.919017371493155, 1168.1729508072033)),
}


@pytest.mark.parametrize("seed", sorted(UNIFORM_ON_MAIN))
def test_uniform_directions_are_the_stream_of_main(seed):
    stopped, lengths, (n_segments, total, weighted) = UNIFORM_ON_MAIN[seed]
    for g in (gilbert_cracks(8, size=1.0, rng=seed), gilbert_cracks(8, size=1.0, rng=seed, directions="uniform")):
        assert g["stopped_on"].ravel().tolist() == stopped
        assert g["lengths"].ravel().tolist() == lengths        # bit for bit
        seg = g["segments"]
        assert len(seg) == n_segments
        assert float(seg.sum()) == total
        assert float(np.abs(seg).ravel() @ np.arange(seg.size)) == weighted


def test_default_is_uniform_and_seed_positions_do_not_depend_on_directions():
    a = gilbert_tessellation(100, size=10.0, rng=8)
    b = gilbert_tessellation(100, size=10.0, rng=8, directions="uniform")
    assert np.array_equal(a.nodes, b.nodes) and np.array_equal(a.edges, b.edges)
    u = gilbert_cracks(100, size=10.0, rng=8)
    o = gilbert_cracks(100, size=10.0, rng=8, directions="orthogonal")
    assert np.array_equal(u["seeds"], o["seeds"])              # drawn first in both
    assert not np.array_equal(u["directions"], o["directions"])


def _family_offset(g) -> tuple[float, np.ndarray]:
    """θ₀ of the cracks (degrees, in [0, 90)), and each segment's distance (degrees) to θ₀ or θ₀ + 90°, mod 180°."""
    theta0 = float(np.degrees(np.arctan2(g["directions"][0, 1], g["directions"][0, 0])) % 90.0)
    d = g["segments"][:, 1] - g["segments"][:, 0]
    r = (np.degrees(np.arctan2(d[:, 1], d[:, 0])) - theta0) % 90.0
    return theta0, np.minimum(r, 90.0 - r)


@pytest.mark.parametrize("seed", [0, 3])
def test_orthogonal_segments_have_two_perpendicular_directions(seed):
    g = gilbert_cracks(1500, size=100.0, rng=seed, directions="orthogonal")
    theta0, off = _family_offset(g)
    assert off.max() < 1e-6    # every segment along θ₀ or θ₀ + 90° (measured: below 2e-9°)
    d = g["segments"][:, 1] - g["segments"][:, 0]
    family = np.isclose((np.degrees(np.arctan2(d[:, 1], d[:, 0])) - theta0) % 180.0, 90.0, atol=1e-6)
    assert 0.4 < family.mean() < 0.6   # both families, each seed choosing with probability 1/2
    # the uniform start has no such structure
    _, off_u = _family_offset(gilbert_cracks(1500, size=100.0, rng=seed))
    assert (off_u > 1.0).mean() > 0.9


def _corner_angle_shares(mosaic) -> tuple[np.ndarray, np.ndarray]:
    """Shares of the interior corner angles below 170° (T's straight sides left out), 5° bins centred on 0, 5, ..."""
    a = junction_angles(mosaic)
    a = a[a < 170.0]
    counts, edges = np.histogram(a, bins=np.arange(-2.5, 172.6, 5.0))
    return counts / counts.sum(), 0.5 * (edges[:-1] + edges[1:])


@pytest.mark.parametrize("seed", [0, 5])
def test_orthogonal_junctions_are_right_angled_ts(seed):
    m = gilbert_tessellation(1500, size=100.0, rng=seed, directions="orthogonal")
    m.validate()
    assert m.n_nodes == 2 * 1500 + 4
    # every interior node: three cells, angles 90°, 90°, 180° up to floating point (measured: 1.5e-9°)
    entries = m.interior_nodes[m.cell_nodes]
    a = np.rad2deg(m.corner_angles[entries])
    node = m.cell_nodes[entries]
    assert (np.bincount(node, minlength=m.n_nodes)[m.interior_nodes] == 3).all()
    order = np.lexsort((a, node))
    per_node = a[order].reshape(-1, 3)
    np.testing.assert_allclose(per_node, np.tile([90.0, 90.0, 180.0], (len(per_node), 1)), rtol=0, atol=1e-6)
    assert np.array_equal(np.sort(junction_angles(m)), np.sort(a))
    # the histogram peaks at 90°: it holds every angle below 170°
    share, centre = _corner_angle_shares(m)
    assert centre[np.argmax(share)] == 90.0 and share.max() == 1.0
    counts, edges = junction_angle_histogram(m, bin_width=5.0)
    assert counts[(edges[:-1] >= 85.0) & (edges[1:] <= 95.0)].sum() == 2 * counts[edges[:-1] >= 175.0].sum()


@pytest.mark.parametrize("seed", [0, 5])
def test_uniform_junction_angles_are_broad(seed):
    # with uniform directions a tip meets a crack at angle θ with density ∝ sin θ, so the 5° bin at 90°
    # holds about sin(2.5°) = 4.4 % of the corner angles (measured 4.0 % over three seeds), no peak
    share, centre = _corner_angle_shares(gilbert_tessellation(1500, size=100.0, rng=seed))
    at_90 = share[centre == 90.0][0]
    assert 0.02 < at_90 < 0.08
    assert share.max() < 0.08
    assert share[(centre >= 45) & (centre <= 135)].min() > 0.5 * at_90
