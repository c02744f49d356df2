"""Figures of runs and ensembles: the time axis (T or cycle, its log rule), the reference points, T-less runs."""

from __future__ import annotations

import io
from types import SimpleNamespace

import numpy as np
import pytest

from crackvision.synth import hexagon_lattice
from sim import plots, run_simulation

# The reference table of the metrics spec ("Reference values"), typed in here from the table:
# name on the figure -> (n, v, D, λ); None where the table has no D.
SPEC_TABLE = {
    "paper: real mud crack I": (2.87, 5.42, 0.387, 0.774),
    "paper: real mud crack II": (2.95, 5.60, 0.399, 0.791),
    "paper: real honeycomb": (3.00, 6.00, 0.765, 0.904),
    "Poisson–Voronoi (τ = 10°)": (2.94, 5.8, None, 0.725),
    "CVT (Lloyd-converged Voronoi)": (3.0, 6.0, None, 0.893),
    "regular hexagons": (3.0, 6.0, 1.0, 0.9069),
}

ANGLE_EDGES = np.arange(0.0, 365.0, 5.0)


def _trajectory(cycles: int, lam, *, T=None) -> dict:
    """A synthetic trajectory: λ as given, the other metrics following it, T if given."""
    c = np.arange(cycles + 1, dtype=float)
    lam = np.asarray(lam, dtype=float)
    s = (lam - lam[0]) / (lam[-1] - lam[0])         # 0 -> 1
    t = {"cycle": c, "lambda": lam, "n": 2 + s, "v": 4 + 2 * s, "D": 0.33 + 0.1 * s, "p": 0.6 - 0.5 * s,
         "d_H_rel": 0.5 - 0.3 * s, "d_M_rel": 0.2 - 0.1 * s, "E": 900 - 100 * s, "epsilon": 50 - 5 * s,
         "epsilon_hat": 1.6 - 0.4 * s}
    if T is not None:
        t["T"] = np.asarray(T, dtype=float)
    return t


def _result(trajectory: dict) -> SimpleNamespace:
    """What the figure functions read of a SimulationResult."""
    rows = len(trajectory["cycle"])
    counts = np.zeros((rows, len(ANGLE_EDGES) - 1), dtype=np.int64)
    counts[:, 18] = 10     # 90-95°
    counts[:, 24] = 5      # 120-125°
    m = hexagon_lattice(4, 4)
    return SimpleNamespace(trajectory=trajectory, angle_counts=counts, angle_bin_edges=ANGLE_EDGES, initial=m,
                           final=m, parameters={}, fits={})


def _approach(x: np.ndarray, tau: float) -> np.ndarray:
    """λ rising from 0.45 towards 0.83 as 1 - exp(-x / tau): half its change at x = tau ln 2."""
    return 0.45 + 0.38 * (1 - np.exp(-x / tau)) / (1 - np.exp(-x[-1] / tau))


def _summary(groups: dict) -> dict:
    """A synthetic ensemble summary {group: (T or None, λ mean)} with bands ±0.01 and ±0.02 about the mean."""
    out = {}
    for name, (T, lam) in groups.items():
        c = np.arange(len(lam))
        mean = {"lambda": lam, "n": 2 + (lam - 0.45), "v": 4 + 2 * (lam - 0.45), "D": 0.33 + 0 * lam,
                "p": 0.5 + 0 * lam, "d_H_rel": 0.3 + 0 * lam}
        if T is not None:
            mean["T"] = T
        entry = {"cycle": c, "count": {k: np.full(len(c), 30) for k in mean}, "mean": mean,
                 "sd": {k: np.full(len(c), 0.01) for k in mean}}
        for q, d in (("q05", -0.02), ("q25", -0.01), ("q50", 0.0), ("q75", 0.01), ("q95", 0.02)):
            entry[q] = {k: v + d for k, v in mean.items()}
        out[name] = entry
    return out


def _lines(ax) -> dict:
    return {ln.get_label(): ln for ln in ax.get_lines()}


def test_reference_points_are_at_the_spec_numbers():
    c = np.arange(41.0)
    fig = plots.figure_trajectory(_result(_trajectory(40, _approach(c, 3.0), T=0.05 * c)))
    ax_nv, ax_dl = fig.axes[:2]
    nv, dl = _lines(ax_nv), _lines(ax_dl)
    for name, (n, v, D, lam) in SPEC_TABLE.items():
        assert nv[name].get_xdata().tolist() == [n] and nv[name].get_ydata().tolist() == [v]
        if D is None:   # a vertical line at λ on the (D, λ) plane, named as such
            line = dl[f"{name}: λ (no D tabulated)"]
            assert np.all(np.asarray(line.get_xdata()) == lam)
        else:
            assert dl[name].get_xdata().tolist() == [lam] and dl[name].get_ydata().tolist() == [D]
    legend_names = {t.get_text() for t in ax_nv.get_legend().get_texts()}
    assert set(SPEC_TABLE) <= legend_names
    # the colour of the run is T
    assert fig.axes[-1].get_ylabel().startswith("T ")


@pytest.mark.parametrize("tau, scale", [(0.02, "symlog"), (0.05, "symlog"), (0.3, "linear"), (None, "linear")])
def test_log_rule_on_runs(tau, scale):
    # λ makes half its change at tau ln 2 of the range (tau = 0.05: 3.5 %, 0.3: 21 %); None: a straight ramp (50 %)
    c = np.arange(101.0)
    T = 0.04 * c
    lam = 0.45 + 0.38 * c / 100 if tau is None else _approach(T, tau * T[-1])
    fig = plots.figure_metrics(_result(_trajectory(100, lam, T=T)))
    ax = fig.axes[0]
    assert ax.get_xscale() == scale
    if scale == "symlog":
        assert ax.xaxis.get_transform().linthresh == pytest.approx(T[1])   # linear up to the first cycle's T
    assert ax.get_xlim() == pytest.approx((0.0, T[-1]))                    # T = 0 stays on the axis


@pytest.mark.parametrize("tau, scale", [(0.03, "symlog"), (0.4, "linear")])
def test_log_rule_on_ensemble_bands(tau, scale):
    c = np.arange(61.0)
    T = 0.1 * c
    fig = plots.figure_ensemble_bands(_summary({"paper": (T, _approach(T, tau * T[-1]))}))
    assert fig.axes[0].get_xscale() == scale
    mean_line = next(ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("paper"))
    np.testing.assert_array_equal(mean_line.get_xdata(), T)   # drawn against T
    assert fig.axes[5].get_xlabel().startswith("T ")     # the bottom of the six panels
    assert fig.axes[6].get_xlabel() == "cycle"               # one group: its cycles along the top


def test_log_rule_needs_every_group_fast_on_the_common_range():
    c = np.arange(61.0)
    fast = (0.1 * c, _approach(0.1 * c, 0.1))      # half its change at T = 0.07 of 6
    slow = (0.1 * c, _approach(0.1 * c, 3.0))      # at T = 2.1
    assert plots.figure_ensemble_bands(_summary({"a": fast})).axes[0].get_xscale() == "symlog"
    assert plots.figure_ensemble_bands(_summary({"a": fast, "b": slow})).axes[0].get_xscale() == "linear"


def test_T_axis_labels_the_cycles_along_the_top():
    c = np.arange(51.0)
    T = 0.002 * c ** 2 + 0.01 * c            # a gain that grows: T not proportional to the cycle
    fig = plots.figure_metrics(_result(_trajectory(50, 0.45 + 0.38 * c / 50, T=T)))
    assert fig.axes[0].get_xscale() == "linear"
    np.testing.assert_array_equal(fig.axes[0].get_lines()[0].get_xdata(), T)
    top = fig.axes[-1]
    assert top.get_xlabel() == "cycle" and top.get_xlim() == fig.axes[0].get_xlim()
    labels = [int(t.get_text()) for t in top.get_xticklabels()]
    assert len(labels) >= 3
    np.testing.assert_allclose(top.get_xticks(), 0.002 * np.array(labels) ** 2 + 0.01 * np.array(labels))
    # the histograms are labelled with both
    fig = plots.figure_angle_histograms(_result(_trajectory(50, 0.45 + 0.38 * c / 50, T=T)))
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert texts == ["initial (T = 0, cycle 0)", f"final (T = {T[-1]:.3g}, cycle 50)"]


def test_ensemble_groups_with_different_gains_get_no_cycle_axis():
    c = np.arange(41.0)
    lam = 0.45 + 0.38 * c / 40
    one = plots.figure_ensemble_bands(_summary({"a": (0.1 * c, lam)}))
    two = plots.figure_ensemble_bands(_summary({"a": (0.1 * c, lam), "b": (0.2 * c, lam)}))
    assert len(one.axes) == len(two.axes) + 1 and one.axes[-1].get_xlabel() == "cycle"


def test_figures_without_T_are_drawn_against_the_cycle():
    c = np.arange(81.0)
    r = _result(_trajectory(80, _approach(c, 2.0)))
    fig = plots.figure_metrics(r)
    assert len(fig.axes) == 6                                   # no cycle axis on top
    assert fig.axes[-1].get_xlabel() == "cycle" and fig.axes[0].get_xscale() == "symlog"
    np.testing.assert_array_equal(fig.axes[0].get_lines()[0].get_xdata(), c)
    assert [t.get_text() for t in fig.axes[-1].get_xticklabels()][:3] == ["0", "1", "2"]
    texts = [t.get_text() for t in plots.figure_angle_histograms(r).axes[0].get_legend().get_texts()]
    assert texts == ["initial (cycle 0)", "final (cycle 80)"]
    assert plots.figure_trajectory(r).axes[-1].get_ylabel() == "cycle"
    bands = plots.figure_ensemble_bands(_summary({"a": (None, _approach(c, 2.0))}))
    assert bands.axes[-1].get_xlabel() == "cycle"
    for make in (plots.figure_mosaics, plots.figure_energy):
        assert isinstance(make(r).axes[0].get_title(), str)


def test_a_T_that_does_not_grow_falls_back_to_the_cycle():
    c = np.arange(21.0)
    fig = plots.figure_metrics(_result(_trajectory(20, 0.45 + 0.01 * c, T=np.zeros(21))))
    assert fig.axes[-1].get_xlabel() == "cycle" and len(fig.axes) == 6
    np.testing.assert_array_equal(fig.axes[0].get_lines()[0].get_xdata(), c)


def test_figures_of_a_real_run_with_and_without_T():
    # (write_run renders every figure of a real run in test_sim_cli; here the T-less copy of one is built too)
    r = run_simulation(n_seeds=30, size=10.0, rng=1, hausdorff=False)
    drop_T = SimpleNamespace(**{k: getattr(r, k) for k in ("initial", "final", "angle_counts", "angle_bin_edges",
                                                            "parameters", "fits")},
                             trajectory={k: v for k, v in r.trajectory.items() if k != "T"})
    for result in (r, drop_T):
        for make in (plots.figure_mosaics, plots.figure_angle_histograms, plots.figure_energy):
            make(result)
        fig = plots.figure_metrics(result)
        assert fig.axes[0].get_lines()[0].get_xdata()[0] == 0.0      # cycle 0 or T = 0
    buf = io.BytesIO()
    plots.figure_metrics(drop_T).savefig(buf, format="png")
    assert buf.getvalue()[:4] == b"\x89PNG"


def test_converged_members_keep_their_time_growing_in_the_summary(tmp_path):
    # two members with T = 0.25 x cycle: one converged after cycle 3, the other ran to cycle 6; the summary's
    # time of cycle t is 0.25 t for both (a converged member's mosaic stays, its time does not)
    from sim.ensemble import ensemble_summary
    from sim.output import write_trajectory_csv
    from sim.run import TRAJECTORY_COLUMNS

    members = []
    for name, cycles, converged in (("seed-0", 3, True), ("seed-1", 6, False)):
        c = np.arange(cycles + 1, dtype=float)
        t = {k: 0.5 + 0.01 * c for k in TRAJECTORY_COLUMNS}
        t.update(cycle=c, T=0.25 * c)
        d = tmp_path / "members" / name
        d.mkdir(parents=True)
        counts = np.ones((cycles + 1, len(ANGLE_EDGES) - 1), int)
        write_trajectory_csv(SimpleNamespace(trajectory=t, angle_bin_edges=ANGLE_EDGES, angle_counts=counts),
                             d / "trajectory.csv")
        (d / "run.json").write_text(f'{{"converged": {str(converged).lower()}}}')
        members.append({"name": name, "group": "all"})
    entry = ensemble_summary(tmp_path, members)["all"]
    np.testing.assert_allclose(entry["mean"]["T"], 0.25 * np.arange(7), rtol=1e-12)
    np.testing.assert_allclose(entry["q05"]["T"], 0.25 * np.arange(7), rtol=1e-12)
    # the metrics of the converged member are held: the mean λ at cycle 6 is that of 0.53 and 0.56
    assert entry["mean"]["lambda"][6] == pytest.approx((0.53 + 0.56) / 2, rel=1e-12)
    fig = plots.figure_ensemble_bands({"all": entry})
    assert fig.axes[-1].get_xlabel() == "cycle"          # T grows with every cycle: the cycle axis is drawn
