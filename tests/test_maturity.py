"""The maturity time T: runs with other a, b, N, kappa lie on one curve in T (docs/simulation.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.gilbert import gilbert_tessellation
from sim.run import run_simulation
from sim.springs import SpringParameters

T_MAX = 4.0
GRID = np.linspace(0.25, 0.95 * T_MAX, 40)


def _lambda_in_T(start, **params) -> np.ndarray:
    p = SpringParameters(**params)
    r = run_simulation(start, **params, stop="paper", tol=0.0, max_cycles=int(math.ceil(T_MAX / p.maturity_step)) + 1,
                       hausdorff=False)
    t = r.trajectory
    np.testing.assert_allclose(t["T"], t["cycle"] * p.maturity_step, rtol=1e-12)
    return np.interp(GRID, t["T"], t["lambda"])


@pytest.fixture(scope="module")
def band():
    """The paper's setup from four other Gilbert starts: the seed-to-seed sd of lambda at each T."""
    runs = [_lambda_in_T(gilbert_tessellation(120, size=100.0, rng=s)) for s in (2, 3, 4, 5)]
    return np.std(runs, axis=0, ddof=1)


@pytest.fixture(scope="module")
def start():
    return gilbert_tessellation(120, size=100.0, rng=1)


def _equal_gain_kappa(**changed) -> float:
    from scipy.optimize import brentq

    target = SpringParameters().maturity_step
    return brentq(lambda k: SpringParameters(**changed, kappa=k).maturity_step - target, 1e-3,
                  0.6 / SpringParameters(**changed).shrink, xtol=1e-12)


def test_runs_at_equal_gain_per_cycle_are_the_same_curve(start, band):
    ref = _lambda_in_T(start)
    same = _lambda_in_T(start, a=0.07, kappa=_equal_gain_kappa(a=0.07))
    assert np.abs(same - ref).max() < 0.1 * band.min()


@pytest.mark.parametrize("params", [{"kappa": 0.3}, {"a": 0.02}, {"b": 1.5}, {"N": 3}],
                         ids=["kappa", "a", "b", "N"])
def test_runs_at_other_gains_collapse_onto_one_curve_in_T_within_the_band(start, band, params):
    ref = _lambda_in_T(start)
    other = _lambda_in_T(start, **params)
    assert np.abs(other - ref).max() <= 1.5 * band.max()
    # against cycles as the clock the same runs are far apart: T is what makes them comparable
    p = SpringParameters(**params)
    cycles_T = GRID / SpringParameters().maturity_step
    by_cycle = np.interp(cycles_T * p.maturity_step, GRID, other)  # the run read at the same cycle number
    assert np.abs(by_cycle - ref).max() > 3 * band.max()
