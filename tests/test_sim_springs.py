"""One wetting–drying cycle: hand-computed moves, the spring-by-spring model, parameters, the stable bound."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crackvision.errors import ParameterError
from crackvision.mosaic import Mosaic
from crackvision.synth import hexagon_lattice, square_lattice
from sim.gilbert import gilbert_tessellation
from sim.springs import (
    InstabilityError,
    SpringModel,
    SpringParameters,
    monotone_kappa_bound,
    stable_kappa_bound,
    wetting_drying_cycle,
)


def _t_mosaic() -> Mosaic:
    """Box [0, 2]², a crack along y = 1 and a crack from (0.5, 1) up to the top: one T."""
    return Mosaic.from_segments([[[0, 1], [2, 1]], [[0.5, 1], [0.5, 2]]], domain=(0, 0, 2, 2))


def _node(m: Mosaic, xy) -> int:
    i = int(np.argmin(np.hypot(*(m.nodes - np.asarray(xy, float)).T)))
    assert np.allclose(m.nodes[i], xy)
    return i


def test_one_cycle_by_hand():
    # a = 0.5, b = 2, N = 1: s = 1 - (1 - 0.5/2) = 1/4 shrink, r = a/b = 1/4 swell, kappa = 1.
    # Centroids: bottom (1, 0.5), top left (0.25, 1.5), top right (1.25, 1.5).
    # T node (0.5, 1), three springs: g = sum C - 3 x = (2.5, 3.5) - (1.5, 3) = (1, 0.5).
    #   drying  x1 = x + s g = (0.75, 1.125); g1 = sum C - 3 x1 = (0.25, 0.125)
    #   wetting x2 = x1 - r g1 = (0.6875, 1.09375)
    # top node (0.5, 2) slides along y = 2: g = (1.5, 3) - 2 (0.5, 2) = (0.5, -1) -> (0.5, 0)
    #   x1 = (0.625, 2); g1 = (1.5, 3) - 2 x1 = (0.25, -1) -> (0.25, 0); x2 = (0.5625, 2)
    # left node (0, 1): g = (1.25, 2) - 2 (0, 1) = (1.25, 0): no move along x = 0; right node likewise.
    m = _t_mosaic()
    after = wetting_drying_cycle(m, a=0.5, b=2.0, N=1, kappa=1.0)
    expected = {(0.5, 1): (0.6875, 1.09375), (0.5, 2): (0.5625, 2.0), (0, 1): (0, 1), (2, 1): (2, 1),
                (0, 0): (0, 0), (2, 0): (2, 0), (2, 2): (2, 2), (0, 2): (0, 2)}
    for before_xy, after_xy in expected.items():
        assert np.allclose(after.nodes[_node(m, before_xy)], after_xy, rtol=0, atol=1e-15)
    assert np.array_equal(m.nodes[_node(m, (0.5, 1))], [0.5, 1.0])  # the input is not modified


def _cycle_spring_by_spring(m: Mosaic, a: float, b: float, N: int, kappa: float) -> np.ndarray:
    """The spec's cycle written out spring by spring, with d0, n̂ and the N drying steps explicitly."""
    centroids = m.cell_centroids
    x = np.array(m.nodes)
    cells_of = [[] for _ in range(m.n_nodes)]
    for f in range(m.n_cells):
        for u in m.cell(f):
            cells_of[u].append(f)
    x0, y0, x1, y1 = m.domain.bounds
    tol = 1e-9 * (x1 - x0)

    def constrain(u, dx):
        on_x = abs(x[u, 0] - x0) < tol or abs(x[u, 0] - x1) < tol
        on_y = abs(x[u, 1] - y0) < tol or abs(x[u, 1] - y1) < tol
        return np.array([0.0 if on_x else dx[0], 0.0 if on_y else dx[1]])

    def move(dry: bool):
        step = np.zeros_like(x)
        for u in range(m.n_nodes):
            for f in cells_of[u]:
                d0 = math.dist(x[u], centroids[f])
                n_hat = (centroids[f] - x[u]) / d0
                if dry:
                    d = d0
                    for n in range(1, N + 1):
                        d = d * (1 - a / b**n)
                    step[u] += kappa * (d0 - d) * n_hat
                else:
                    step[u] += kappa * (d0 - d0 * (1 + a / b)) * n_hat
            step[u] = constrain(u, step[u])
        return step

    x = x + move(True)
    x = x + move(False)
    return x


def test_cycle_equals_the_spring_by_spring_model():
    m = gilbert_tessellation(40, size=10.0, rng=3)
    for a, b, N, kappa in [(0.05, 1.2, 25, 1.0), (0.3, 1.7, 4, 0.7)]:
        expected = _cycle_spring_by_spring(m, a, b, N, kappa)
        got = wetting_drying_cycle(m, a=a, b=b, N=N, kappa=kappa).nodes
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


def test_shrink_is_the_product_of_the_drying_steps():
    for a, b, N in [(0.05, 1.2, 25), (0.5, 1.5, 3), (0.9, 1.0001, 40)]:
        prod = np.prod([1 - a / b**n for n in range(1, N + 1)])
        assert math.isclose(SpringParameters(a=a, b=b, N=N).shrink, 1 - prod, rel_tol=1e-12)
    # a -> 0: s = sum a/b^n to first order = a (1 - b^-N) / (b - 1), with no cancellation
    p = SpringParameters(a=1e-9, b=1.2, N=25)
    assert math.isclose(p.shrink, 1e-9 * (1 - 1.2**-25) / 0.2, rel_tol=1e-8)
    # N = 10^4: b^n underflows quietly, s equals the infinite product to rounding
    assert math.isclose(SpringParameters(N=10_000).shrink, SpringParameters(N=2_000).shrink, rel_tol=1e-15)


def test_stable_bound_solves_the_gain_equation():
    # gain G(z) = (s - r) z + r s z^2 at z = k kappa; the bounds are G = 2 (stable) and G = 1 (monotone)
    for a, b, N, k in [(0.05, 1.2, 25, 3), (0.05, 1.2, 25, 4), (1e-9, 1.2, 25, 3), (1.2 - 1e-9, 1.2, 25, 3),
                       (0.05, 1.0001, 25, 3), (0.05, 1.2, 1, 3)]:
        p = SpringParameters(a=a, b=b, N=N)
        s, r = p.shrink, p.swell
        for bound, target in ((stable_kappa_bound(a, b, N, k_max=k), 2.0), (monotone_kappa_bound(a, b, N, k_max=k), 1.0)):
            z = k * bound
            assert math.isclose((s - r) * z + r * s * z * z, target, rel_tol=1e-9)
    # N = 1: s = r, so G = r^2 z^2 and the stable bound is sqrt(2) / (r k)
    assert math.isclose(stable_kappa_bound(0.05, 1.2, 1, k_max=3), math.sqrt(2) / (0.05 / 1.2 * 3), rel_tol=1e-12)


def test_centre_node_move_to_first_order():
    # A node whose cells do not move (centroids fixed) approaches its target by the factor 1 - G each cycle:
    # perturb the centre of a 2 x 2 grid; the four centroids move, so compare with one node only at first order.
    m = square_lattice(2, 2)
    centre = _node(m, (1, 1))
    x = np.array(m.nodes)
    x[centre] += [1e-6, 0.0]
    model = SpringModel(m, SpringParameters(kappa=0.5))
    moved = m.with_nodes(x)
    new = model.step(moved.nodes, moved.cell_centroids)
    # each cell is a unit square with one corner moved by e: its centroid moves by e/4 (first order, in x)
    # so sum C - 4 x changes by 4 (e/4) - 4 e = -3 e; the move is kappa c_4 (-3 e)
    c4 = model.params.gain(4) / model.params.kappa
    assert math.isclose(new[centre, 0] - x[centre, 0], 0.5 * c4 * -3e-6, rel_tol=1e-4)


def test_honeycomb_is_a_fixed_point():
    m = hexagon_lattice(6, 5)
    after = wetting_drying_cycle(m)
    np.testing.assert_allclose(after.nodes, m.nodes, rtol=0, atol=1e-12)


def test_kappa_beyond_the_bound_is_refused_with_the_bound():
    m = gilbert_tessellation(30, size=10.0, rng=0)
    bound = stable_kappa_bound(0.05, 1.2, 25, k_max=3)
    with pytest.raises(InstabilityError, match=rf"kappa = 3 is beyond the stable bound kappa < {bound:.4g}"):
        wetting_drying_cycle(m, kappa=3.0)


def test_inverted_cell_is_an_error_never_a_returned_mosaic():
    # between the monotone and the stable bound the first steps overshoot on thin Gilbert cells
    m = gilbert_tessellation(120, size=100.0, rng=3)
    with pytest.raises(InstabilityError, match=r"kappa = 2 is below the stable bound kappa < 2\.638 but above "
                       r"the no-overshoot bound 1\.505 .*turned inside out"):
        wetting_drying_cycle(m, kappa=2.0)


@pytest.mark.parametrize(
    "kwargs, pattern",
    [({"a": 0.0}, r"^a = 0\.0 must be positive"), ({"a": -0.1}, r"^a = -0\.1 must be positive"),
     ({"b": 1.0}, r"^b = 1\.0 must be greater than 1"), ({"b": 0.5, "a": 0.1}, r"^b = 0\.5 must be greater than 1"),
     ({"a": 1.2, "b": 1.2}, r"^a = 1\.2 must be smaller than b = 1\.2"),
     ({"a": 3.0, "b": 2.0}, r"^a = 3\.0 must be smaller than b = 2\.0"), ({"N": 0}, r"^N = 0 must be at least 1"),
     ({"N": 2.5}, r"^N must be an integer"), ({"kappa": 0.0}, r"^kappa = 0\.0 must be positive"),
     ({"kappa": float("nan")}, r"^kappa must be finite"), ({"a": "x"}, r"^a must be a number")],
)
def test_invalid_parameters_are_named(kwargs, pattern):
    with pytest.raises(ParameterError, match=pattern):
        SpringParameters(**kwargs)


def test_the_spectral_radius_is_the_largest_eigenvalue_of_the_finite_difference_jacobian():
    from crackvision.synth import poisson_voronoi
    from sim.springs import cycle_spectral_radius

    m = poisson_voronoi(25, size=5.0, rng=3)
    model = SpringModel(m)
    free = np.flatnonzero(~model.on_boundary)
    # the operator on the free nodes' coordinates, column by column (central differences)
    idx = [(v, a) for v in free for a in (0, 1)]
    J = np.zeros((len(idx), len(idx)))
    h = 1e-6
    for j, (v, a) in enumerate(idx):
        cols = []
        for sign in (1, -1):
            x = np.array(m.nodes)
            x[v, a] += sign * h
            cols.append(model.incidence @ m.with_nodes(x).cell_centroids)
        dC = (cols[0] - cols[1]) / (2 * h)
        e = np.zeros(m.nodes.shape)
        e[v, a] = 1.0
        Lcol = model.springs_per_node[:, None] * e - dC
        J[:, j] = [Lcol[w, b] for w, b in idx]
    expected = np.abs(np.linalg.eigvals(J)).max()
    assert cycle_spectral_radius(m, model, iterations=300) == pytest.approx(expected, rel=1e-3)


def test_a_kappa_between_the_mosaics_spectral_bound_and_the_fixed_centroid_estimate_is_refused():
    from sim.gilbert import gilbert_tessellation
    from sim.run import run_simulation

    m = gilbert_tessellation(120, size=100.0, rng=1)
    bound, mu = SpringModel(m).spectral_kappa_bound(m)
    assert mu > 3 and bound < SpringParameters().kappa_bound(3)
    kappa = 0.5 * (bound + SpringParameters().kappa_bound(3))
    with pytest.raises(InstabilityError, match=rf"beyond the stable bound kappa < {bound:.4g} of this mosaic"):
        run_simulation(m, kappa=kappa, max_cycles=1)
