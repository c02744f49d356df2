"""Ensembles and sweeps (issue 16): members equal single runs bit for bit (on a LocalCluster of two worker
processes), the summary's statistics, resuming, compare on an ensemble, bad input."""

from __future__ import annotations

import csv
import json
import os

import numpy as np
import pytest

from cli_helpers import one_error_line, run
from crackvision.compare import compare
from sim.ensemble import ensemble_members, read_summary_csv, run_ensemble

SMALL = ["--seeds", "30", "--size", "20", "--max-cycles", "8", "--tol", "2e-4", "--quiet"]
OPTIONS = dict(n_seeds=30, size=20.0, max_cycles=8, tol=2e-4)


@pytest.fixture(scope="module")
def six(tmp_path_factory, cluster):
    """An ensemble of 6 seeds run through the CLI on the cluster, and the 6 single runs of the same seeds."""
    d = tmp_path_factory.mktemp("ens")
    code = run(["simulate", "--out", str(d / "ens"), "--ensemble", "6", "--rng-seed", "11", *SMALL,
                "--scheduler", cluster.scheduler_address])
    assert code == 0
    for seed in range(11, 17):
        assert run(["simulate", "--out", str(d / f"single-{seed}"), "--rng-seed", str(seed), *SMALL]) == 0
    return d


def _npz(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.slow
def test_members_equal_single_runs_bit_for_bit(six):
    members = sorted(os.listdir(six / "ens" / "members"))
    assert members == [f"seed-{s}" for s in range(11, 17)]
    for seed in range(11, 17):
        a, b = six / "ens" / "members" / f"seed-{seed}", six / f"single-{seed}"
        for name in ("trajectory.csv", "initial.geojson", "final.geojson", "run.json"):
            assert (a / name).read_bytes() == (b / name).read_bytes(), (seed, name)
        za, zb = _npz(a / "nodes.npz"), _npz(b / "nodes.npz")
        assert za.keys() == zb.keys() and all(np.array_equal(za[k], zb[k]) for k in za)
        assert sorted(os.listdir(a)) == sorted(os.listdir(b))


@pytest.mark.slow
def test_summary_is_the_statistics_of_the_members(six):
    summary = read_summary_csv(six / "ens" / "summary.csv")["all"]
    runs = []
    for seed in range(11, 17):
        with open(six / f"single-{seed}" / "trajectory.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        converged = json.loads((six / f"single-{seed}" / "run.json").read_text())["converged"]
        runs.append(([float(r["lambda"]) for r in rows], converged))
    last = max(len(x) for x, _ in runs)
    assert len(summary["cycle"]) == last
    for t in (0, 1, last - 1):
        x = [v[t] if t < len(v) else v[-1] for v, conv in runs if t < len(v) or conv]
        assert summary["count"]["lambda"][t] == len(x)
        assert summary["mean"]["lambda"][t] == pytest.approx(np.mean(x), rel=1e-12)
        assert summary["sd"]["lambda"][t] == pytest.approx(np.std(x, ddof=1), rel=1e-9)
        assert summary["q05"]["lambda"][t] == pytest.approx(np.quantile(x, 0.05), rel=1e-12)
        assert summary["q50"]["lambda"][t] == pytest.approx(np.median(x), rel=1e-12)
    assert (six / "ens" / "bands.png").stat().st_size > 10_000
    spec = json.loads((six / "ens" / "ensemble.json").read_text())
    assert spec["seeds"] == list(range(11, 17)) and all(m["status"] for m in spec["members"])


def test_interrupted_ensemble_resumes_with_the_rest(tmp_path):
    out = tmp_path / "ens"
    opts = dict(ensemble=4, rng_seed=3, figures=False, hausdorff=False, **OPTIONS)

    def stop(done, total, name):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_ensemble(out, progress=stop, **opts)
    assert len([p for p in (out / "members").iterdir() if (p / "run.json").is_file()]) == 2
    (out / "members" / ".seed-5.abc.tmp").mkdir()  # a member cut off while being written
    ran = []
    e = run_ensemble(out, progress=lambda k, n, name: ran.append(name), **opts)
    assert (e.ran, e.skipped) == (2, 2) and sorted(ran) == ["seed-5", "seed-6"]
    assert sorted(os.listdir(out / "members")) == ["seed-3", "seed-4", "seed-5", "seed-6"]
    assert read_summary_csv(out / "summary.csv")["all"]["count"]["lambda"][0] == 4


def test_sweep_groups_and_compare_on_an_ensemble(tmp_path):
    out = tmp_path / "sweep"
    e = run_ensemble(out, ensemble=2, sweep={"kappa": [0.5, 1.0]}, rng_seed=1, figures=False, **OPTIONS)
    assert [m["name"] for m in e.members] == ["kappa-0.5_seed-1", "kappa-0.5_seed-2", "kappa-1_seed-1",
                                              "kappa-1_seed-2"]
    assert set(e.summary) == {"kappa-0.5", "kappa-1"}
    run_dir = json.loads((out / "members" / "kappa-0.5_seed-1" / "run.json").read_text())
    assert run_dir["parameters"]["kappa"] == 0.5 and run_dir["parameters"]["rng_seed"] == 1
    from crackvision.synth import poisson_voronoi

    c = compare(poisson_voronoi(60, size=20.0, rng=4), out, measure_kwargs={"n_boot": 50}).to_dict()
    assert [p["run"] for p in c["placements"]] == [f"{out} [kappa-0.5]", f"{out} [kappa-1]"]
    assert all("2 runs of the ensemble" in p["resolution"]["how"] for p in c["placements"])


@pytest.mark.parametrize("argv, message", [
    (["--ensemble", "0"], "ensemble must be a number of seeds >= 1"),
    (["--a", "0.05,2"], "a"),
    (["--ensemble", "2", "--from", "{t}/cells.geojson"], "the 2 members of each group would be identical"),
    (["--ensemble", "3", "--kappa", "0.5,1", "--from", "{t}/cells.geojson"], "would be identical"),
    (["--kappa", "0.5,1", "--from", "{t}/cells.geojson"], "cells.geojson"),  # missing: one line naming it
    (["--ensemble", "2", "--jobs", "0"], "positive number of worker processes"),
    (["--kappa", "1,x"], "invalid float value"),
])
def test_bad_ensemble_options(tmp_path, capsys, argv, message):
    argv = [a.format(t=tmp_path) for a in argv]
    code = run(["simulate", "--out", str(tmp_path / "e"), *SMALL, *argv])
    out, err = capsys.readouterr()
    assert code in (1, 2) and message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "e").exists()


def test_another_ensemble_into_the_same_directory_is_refused(tmp_path, capsys):
    out = tmp_path / "e"
    run_ensemble(out, ensemble=1, rng_seed=1, figures=False, hausdorff=False, **OPTIONS)
    before = (out / "ensemble.json").read_text()
    code = run(["simulate", "--out", str(out), "--ensemble", "2", "--rng-seed", "1", *SMALL])
    err = capsys.readouterr().err
    assert code == 1 and "holds another ensemble" in err and len(err.splitlines()) == 1
    assert (out / "ensemble.json").read_text() == before


def test_members_are_named_by_parameters_and_seed():
    names = [m["name"] for m in ensemble_members(ensemble=1, sweep={"a": [0.01], "kappa": [0.5, 1.0]}, rng_seed=9)]
    assert names == ["a-0.01_kappa-0.5_seed-9", "a-0.01_kappa-1_seed-9"]


@pytest.fixture(scope="module")
def start_file(tmp_path_factory):
    from crackvision.io import write_mosaic
    from crackvision.synth import centroidal_voronoi

    path = tmp_path_factory.mktemp("from") / "cells.geojson"
    write_mosaic(centroidal_voronoi(30, size=(20.0, 20.0), rng=5, tol=1e-4), path)
    return path


def test_a_sweep_from_one_mosaic_equals_single_runs_from_it(start_file, cluster, tmp_path):
    """--from FILE with a sweep: one member per value, each byte for byte the single run --from FILE with it."""
    out = tmp_path / "sweep"
    code = run(["simulate", "--out", out, "--from", start_file, "--kappa", "0.5,1", *SMALL, "--no-hausdorff",
                "--scheduler", cluster.scheduler_address])
    assert code == 0
    assert sorted(os.listdir(out / "members")) == ["kappa-0.5", "kappa-1"]
    for kappa, name in (("0.5", "kappa-0.5"), ("1", "kappa-1")):
        single = tmp_path / f"single-{kappa}"
        assert run(["simulate", "--out", single, "--from", start_file, "--kappa", kappa, *SMALL,
                    "--no-hausdorff"]) == 0
        for f in ("trajectory.csv", "initial.geojson", "final.geojson", "run.json"):
            assert (out / "members" / name / f).read_bytes() == (single / f).read_bytes(), (kappa, f)
    spec = json.loads((out / "ensemble.json").read_text())
    assert spec["from"]["path"] == str(start_file) and len(spec["from"]["sha256"]) == 64
    assert [m["seed"] for m in spec["members"]] == [None, None]


def test_one_member_from_a_mosaic_and_resuming_with_another_content(start_file, tmp_path, capsys):
    start = tmp_path / "cells.geojson"
    start.write_bytes(start_file.read_bytes())
    out = tmp_path / "one"
    assert run(["simulate", "--out", out, "--from", start, "--ensemble", "1", *SMALL, "--no-hausdorff"]) == 0
    assert os.listdir(out / "members") == ["run"]
    params = json.loads((out / "members" / "run" / "run.json").read_text())["parameters"]
    assert params["source"] == str(start) and params["rng_seed"] is None
    capsys.readouterr()
    from crackvision.io import write_mosaic
    from crackvision.synth import centroidal_voronoi

    write_mosaic(centroidal_voronoi(25, size=(20.0, 20.0), rng=6, tol=1e-4), start)  # another mosaic, same name
    code = run(["simulate", "--out", out, "--from", start, "--ensemble", "1", *SMALL, "--no-hausdorff"])
    err = capsys.readouterr().err
    assert code == 1 and "holds another ensemble" in err and len(err.splitlines()) == 1


def test_work_limit_with_a_scheduler_counts_its_workers(cluster, tmp_path, capsys):
    """With --scheduler the members' estimate is split over the workers the scheduler reports (2 here): 4 members
    are 2 rounds. Limits between 2 and 4 rounds pass (not run here: --max-memory refuses them), below 2 rounds
    refuse, naming the 2 workers; below one member refuse too."""
    from distributed import Client

    from sim.run import estimate_work

    with Client(cluster) as client:  # a worker killed by an earlier test is back
        client.wait_for_workers(2, timeout=60)
    e = estimate_work(n_seeds=30, size=20.0, max_cycles=8, hausdorff=False).seconds / 60  # one member, minutes
    args = ["simulate", "--out", tmp_path / "e", "--ensemble", "4", *SMALL, "--no-hausdorff", "--scheduler",
            cluster.scheduler_address]
    for limit, refused in ((1.5 * e, True), (0.5 * e, True), (3 * e, False)):
        code = run(args + ["--max-minutes", f"{limit:.6g}", "--max-memory", "1e-6"])  # memory always over
        err = capsys.readouterr().err
        assert code == 1 and len(err.splitlines()) == 1, err
        assert ("--max-minutes" in err) == refused, (limit, err)
        assert "on 2 worker(s)" in err and "--max-memory 1e-06" in err
    assert not (tmp_path / "e").exists()


def test_work_limit_with_a_scheduler_without_workers_is_per_member(tmp_path, capsys):
    import logging

    distributed = pytest.importorskip("distributed")
    from sim.run import estimate_work

    e = estimate_work(n_seeds=30, size=20.0, max_cycles=8, hausdorff=False).seconds / 60
    with distributed.LocalCluster(n_workers=0, processes=True, dashboard_address=":0",
                                  silence_logs=logging.ERROR) as empty:
        code = run(["simulate", "--out", tmp_path / "e", "--ensemble", "50", *SMALL, "--no-hausdorff",
                    "--scheduler", empty.scheduler_address, "--max-minutes", f"{0.5 * e:.6g}"])
    err = capsys.readouterr().err
    assert code == 1 and len(err.splitlines()) == 1 and "no worker yet" in err and "--max-minutes" in err
    assert not (tmp_path / "e").exists()


def test_resuming_an_ensemble_with_a_member_of_another_schema_is_refused_before_any_run(tmp_path, capsys):
    """A member written by an older crackvision (its trajectory.csv without schema_version) cannot be summarised:
    resuming says so in one line naming the member and what to do, before the missing member runs, and changes
    nothing; deleting that member's directory lets the same command simulate it again."""
    import shutil

    out = tmp_path / "ens"
    args = ["simulate", "--out", str(out), "--ensemble", "2", "--rng-seed", "3", "--no-hausdorff", *SMALL]
    assert run(args) == 0
    shutil.rmtree(out / "members" / "seed-4")  # a member still to run when the command is repeated
    traj = out / "members" / "seed-3" / "trajectory.csv"
    with traj.open(newline="") as f:
        rows = list(csv.reader(f))
    k = rows[0].index("schema_version")
    with traj.open("w", newline="") as f:
        csv.writer(f).writerows([r[:k] + r[k + 1:] for r in rows])  # as version 1 wrote it
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    capsys.readouterr()
    assert run(args) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "member seed-3 cannot be resumed" in line and "schema version 1" in line and "new --out" in line
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before  # seed-4 did not run
    shutil.rmtree(out / "members" / "seed-3")
    assert run(args) == 0
    assert read_summary_csv(out / "summary.csv")["all"]["count"]["lambda"][0] == 2
