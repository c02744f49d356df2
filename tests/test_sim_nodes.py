"""Per-cycle node positions: nodes.npz (crackvision.io's node history) and rebuilding a run's mosaics from it."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from crackvision.errors import InputFileError, ParameterError
from crackvision.io import (
    NODE_HISTORY_FORMAT,
    read_mosaic,
    read_node_history,
    write_mosaic,
    write_node_history,
)
from crackvision.metrics import compute_metrics
from crackvision.synth import square_lattice
from sim.output import write_run
from sim.run import run_simulation


def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_the_reader_returns_what_the_writer_wrote(tmp_path):
    rng = np.random.default_rng(0)
    cycles = np.array([0, 3, 6, 7], dtype=np.int64)
    nodes = rng.normal(size=(4, 11, 2)) * 1e3
    before = nodes.copy()
    path = write_node_history(tmp_path / "nodes.npz", cycles, nodes)
    got_cycles, got_nodes = read_node_history(path)
    assert got_cycles.dtype == np.int64 and got_nodes.dtype == np.float64
    np.testing.assert_array_equal(got_cycles, cycles)
    np.testing.assert_array_equal(got_nodes, nodes)  # bit for bit
    np.testing.assert_array_equal(nodes, before)  # the input is not modified
    # cycles given as whole floats (a trajectory column) are written as integers
    write_node_history(tmp_path / "f.npz", cycles.astype(float), nodes)
    assert read_node_history(tmp_path / "f.npz")[0].dtype == np.int64
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left


@pytest.mark.parametrize(
    "cycles, nodes, words",
    [([0, 1], np.zeros((3, 4, 2)), "2 cycles for 3 sets"), ([0, 2, 1], np.zeros((3, 4, 2)), "strictly increasing"),
     ([0.5, 1], np.zeros((2, 4, 2)), "integer"), ([0, 1], np.zeros((2, 4, 3)), r"\(T, V, 2\)"),
     ([0, 1], np.full((2, 4, 2), np.nan), "finite"), ([-1, 1], np.zeros((2, 4, 2)), "non-negative")],
)
def test_the_writer_refuses_what_is_not_a_node_history(tmp_path, cycles, nodes, words):
    with pytest.raises(ParameterError, match=words):
        write_node_history(tmp_path / "nodes.npz", cycles, nodes)
    assert not (tmp_path / "nodes.npz").exists()


def _fake(path, **arrays):
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize(
    "make, words",
    [(lambda p: p.write_text("not an npz"), "corrupt node history"),
     (lambda p: write_mosaic(square_lattice(2, 2), p), "not a crackvision node history"),
     (lambda p: _fake(p, format=np.array(NODE_HISTORY_FORMAT), version=np.array(3), cycle=np.arange(2),
                      nodes=np.zeros((2, 3, 2))), "version 3 .* update crackvision"),
     (lambda p: _fake(p, format=np.array(NODE_HISTORY_FORMAT), version=np.array(1), cycle=np.arange(2)),
      "no nodes array"),
     (lambda p: _fake(p, format=np.array(NODE_HISTORY_FORMAT), version=np.array(1), cycle=np.arange(3),
                      nodes=np.zeros((2, 3, 2))), "3 cycles for 2 sets"),
     (lambda p: _fake(p, format=np.array(NODE_HISTORY_FORMAT), version=np.array(1), cycle=np.arange(2),
                      nodes=np.array([[None]], dtype=object)), "corrupt node history"),
     (lambda p: p.write_bytes(b"PK\x03\x04 truncated"), "corrupt node history")],
    ids=["text", "a mosaic npz", "newer version", "missing array", "inconsistent", "pickled objects", "bad zip"],
)
def test_the_reader_names_a_corrupt_or_unknown_file(tmp_path, make, words):
    path = tmp_path / "nodes.npz"
    make(path)
    with pytest.raises(InputFileError, match=words):
        read_node_history(path)


def test_the_reader_names_a_missing_file_and_a_bare_array(tmp_path):
    with pytest.raises(InputFileError, match="no such file"):
        read_node_history(tmp_path / "nodes.npz")
    np.save(tmp_path / "a.npy", np.zeros((2, 3, 2)))
    with pytest.raises(InputFileError, match="not an npz archive"):
        read_node_history(tmp_path / "a.npy")


def test_a_run_directory_rebuilds_every_recorded_mosaic_from_nodes_npz(tmp_path):
    r = run_simulation(n_seeds=40, size=20.0, rng=3, tol=0.0, max_cycles=20, metrics_every=3, hausdorff=False)
    out = write_run(r, tmp_path / "run", figures=False)
    cycles, nodes = read_node_history(out / "nodes.npz")
    rows = _read_csv(out / "trajectory.csv")
    measured = [int(row["cycle"]) for row in rows if row["lambda"] != ""]
    # every cycle whose metrics were recorded, cycle 0 and the last among them
    assert cycles.tolist() == measured and measured[0] == 0 and measured[-1] == r.n_cycles == 20
    assert measured == [0, 3, 6, 9, 12, 15, 18, 20]
    initial = read_mosaic(out / "initial.geojson")
    assert nodes.shape == (len(cycles), initial.n_nodes, 2)
    np.testing.assert_array_equal(nodes[0], initial.nodes)
    np.testing.assert_array_equal(nodes[-1], read_mosaic(out / "final.geojson").nodes)
    by_cycle = {int(row["cycle"]): row for row in rows}
    for i in (1, 3, len(cycles) - 1):
        m = compute_metrics(initial.with_nodes(nodes[i]), n_boot=0, hausdorff=False)
        row = by_cycle[int(cycles[i])]
        for key, value in (("n", m.n), ("v", m.v), ("D", m.D), ("lambda", m.lambda_)):
            assert value == pytest.approx(float(row[key]), rel=1e-12, abs=1e-12), (int(cycles[i]), key)
    # the result object gives the same mosaics
    np.testing.assert_array_equal(r.mosaic_at(9).nodes, nodes[3])
    with pytest.raises(ParameterError, match="cycle 10 were not kept"):
        r.mosaic_at(10)


def test_without_metrics_the_first_and_last_positions_are_kept():
    r = run_simulation(n_seeds=30, size=10.0, rng=1, tol=0.0, max_cycles=4, metrics=False)
    assert r.node_cycles.tolist() == [0, 4]
    np.testing.assert_array_equal(r.node_positions[0], r.initial.nodes)
    np.testing.assert_array_equal(r.node_positions[1], r.final.nodes)
