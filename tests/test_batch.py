"""Batch measure (issue 16): rows equal one-by-one measure, on a cluster of two worker processes, through a
worker's death, an interrupted batch resumed, and bad input in a batch."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from crackvision import engine
from crackvision.batch import RESULT_COLUMNS, METRIC_COLUMNS, ResultsTable, expand_sources, measure_batch, \
    result_row
from cli_helpers import run
from crackvision.errors import CrackvisionError, InputFileError, ParameterError, reading
from crackvision.measure import measure
from crackvision.render import render_mosaic
from crackvision.synth import centroidal_voronoi, hexagon_lattice

ROOT = Path(__file__).resolve().parents[1]
OPTIONS = {"n_boot": 20}
N_GOOD = 14


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


@pytest.fixture(scope="module")
def photos(tmp_path_factory):
    """20 sources, 200 x 200 px: 14 photos with a known mosaic, 6 bad (corrupt, not an image, uniform, missing,
    truncated JPEG, empty)."""
    d = tmp_path_factory.mktemp("batch")
    names = []
    for k in range(N_GOOD):
        if k % 2:
            m = hexagon_lattice(domain=(0, 0, 200, 200), side=15.0 + k, rotation=3 * k)
        else:
            m = centroidal_voronoi(30 + k, size=(200, 200), rng=k, tol=1e-4)
        img, _ = render_mosaic(m, crack_width=3, rng=k)
        p = d / f"good{k:02d}.png"
        cv2.imwrite(str(p), img)
        names.append(p)
    (d / "corrupt.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4)
    (d / "notes.jpg").write_text("not a photo")
    cv2.imwrite(str(d / "uniform.png"), np.full((200, 200), 128, np.uint8))
    ok, jpg = cv2.imencode(".jpg", cv2.imread(str(names[0])))
    (d / "truncated.jpg").write_bytes(jpg.tobytes()[:300])
    (d / "empty.png").write_bytes(b"")
    names += [d / "corrupt.png", d / "notes.jpg", d / "uniform.png", d / "missing.png", d / "truncated.jpg",
              d / "empty.png"]
    return d, [str(p) for p in names]


@pytest.fixture(scope="module")
def one_by_one(photos):
    """The row of every source measured alone, in this process, by crackvision.measure.measure."""
    _, names = photos
    rows = {}
    for s in names:
        try:
            with reading(s):
                if not os.path.exists(s):
                    raise InputFileError(f"{s}: no such file")
                r = measure(s, **OPTIONS)
            rows[s] = ("ok", result_row(r, source=s, digest="", options=OPTIONS))
        except CrackvisionError as exc:
            rows[s] = ("failed", str(exc))
    assert sum(status == "ok" for status, _ in rows.values()) >= N_GOOD - 1
    return rows


def _check_rows(rows, one_by_one):
    """Every source has exactly one row, equal to its one-by-one row (metrics, parameters, error line)."""
    assert sorted(r["source"] for r in rows) == sorted(one_by_one)
    for r in rows:
        status, expected = one_by_one[r["source"]]
        assert r["status"] == status, r["source"]
        if status == "ok":
            assert {k: v for k, v in r.items() if k != "hash"} == {k: v for k, v in expected.items() if k != "hash"}
            assert len(r["hash"]) == 64
        else:
            assert r["error"] == expected and "\n" not in r["error"]
            assert all(r[k] == "" for k in METRIC_COLUMNS)


def _file_rows(path):
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == RESULT_COLUMNS
    return [dict(zip(RESULT_COLUMNS, r)) for r in rows[1:]]


def test_cluster_rows_equal_one_by_one(photos, one_by_one, cluster, tmp_path):
    d, names = photos
    seen = []
    b = measure_batch([d, d / "missing.png"], results=tmp_path / "r.csv", scheduler=cluster.scheduler_address,
                      progress=lambda done, total, s: seen.append((done, total)), **OPTIONS)
    assert b.where == cluster.scheduler_address
    assert (b.measured, b.skipped, b.failed) == (20, 0, sum(s != "ok" for s, _ in one_by_one.values()))
    _check_rows(b.rows, one_by_one)
    _check_rows(_file_rows(tmp_path / "r.csv"), one_by_one)
    assert [r["source"] for r in b.rows] == expand_sources([d, d / "missing.png"])  # in the order of the sources
    assert seen[-1] == (20, 20) and [k for k, _ in seen] == list(range(1, 21))


def test_worker_killed_mid_batch(photos, one_by_one, cluster, tmp_path):
    from distributed import Client

    d, names = photos
    with Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
    killed = []

    def progress(done, total, source):
        if done == 3 and not killed:  # a worker dies with tasks in hand
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

    b = measure_batch(names, results=tmp_path / "r.csv", scheduler=cluster.scheduler_address, progress=progress,
                      **OPTIONS)
    assert killed
    rows = _file_rows(tmp_path / "r.csv")
    assert len(rows) == 20 == len({r["source"] for r in rows})  # nothing lost, nothing twice
    _check_rows(rows, one_by_one)
    _check_rows(b.rows, one_by_one)


def test_interrupted_batch_resumes_with_the_rest(photos, one_by_one, tmp_path):
    d, names = photos
    results = tmp_path / "r.csv"

    def stop(done, total, source):
        if done == 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        measure_batch(names, results=results, progress=stop, **OPTIONS)
    assert len(_file_rows(results)) == 6
    with open(results, "a", encoding="utf-8") as f:  # a crash in the middle of writing the 7th row
        f.write(names[6] + ",abc,photo,balanced,au")
    measured = []
    b = measure_batch(names, results=results, progress=lambda k, t, s: measured.append(s), **OPTIONS)
    assert (b.measured, b.skipped) == (14, 6)
    first = {r["source"] for r in _file_rows(results)[:6]}
    assert set(measured) - {""} == set(names) - first  # only the rest was measured
    rows = _file_rows(results)
    assert len(rows) == 20 == len({r["source"] for r in rows})
    _check_rows(rows, one_by_one)
    # the same command once more: nothing to do
    again = measure_batch(names, results=results, **OPTIONS)
    assert (again.measured, again.skipped) == (0, 20) and len(_file_rows(results)) == 20


def test_a_changed_photo_or_other_parameters_are_measured_again(photos, tmp_path):
    d, names = photos
    src = tmp_path / "a.png"
    src.write_bytes(Path(names[0]).read_bytes())
    results = tmp_path / "r.csv"
    assert measure_batch([src], results=results, n_boot=0).measured == 1
    b = measure_batch([src], results=results, n_boot=10)  # other parameters: measured, the old row kept
    assert (b.measured, b.other_parameters) == (1, 1)
    src.write_bytes(Path(names[1]).read_bytes())  # other content under the same name
    assert measure_batch([src], results=results, n_boot=0).measured == 1
    assert len(_file_rows(results)) == 3


def test_every_metric_key_of_the_json_has_a_column(photos):
    from crackvision.batch import _NOT_METRICS, _flatten

    d, names = photos
    photo = measure(names[1], n_boot=10, traced=True).to_dict()
    mosaic = measure(hexagon_lattice(6, 6), n_boot=10).to_dict()
    for data in (photo, mosaic):
        flat = _flatten({k: v for k, v in data.items() if k not in _NOT_METRICS})
        assert set(flat) <= set(METRIC_COLUMNS), set(flat) - set(METRIC_COLUMNS)
    assert photo["generations"]["levels"] >= 1


def test_results_table_refuses_a_foreign_file_and_keeps_it(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("source,n\nx.png,3\n")
    with pytest.raises(InputFileError, match="not a results table"):
        ResultsTable(p)
    assert p.read_text() == "source,n\nx.png,3\n"


def test_outputs_folder_and_same_stems_refused(photos, tmp_path):
    d, names = photos
    b = measure_batch(names[:2], outputs=tmp_path / "out", overlays=True, n_boot=0)
    assert b.failed == 0
    stem = Path(names[0]).stem
    assert {f"{stem}.json", f"{stem}.geojson", f"{stem}.png"} <= set(os.listdir(tmp_path / "out"))
    assert json.loads((tmp_path / "out" / f"{stem}.json").read_text())["n"] == float(b.rows[0]["n"])
    other = tmp_path / "sub"
    other.mkdir()
    (other / Path(names[0]).name).write_bytes(Path(names[0]).read_bytes())
    with pytest.raises(ParameterError, match="same outputs"):
        measure_batch([names[0], other / Path(names[0]).name], outputs=tmp_path / "out2")


def test_cli_batch_json_and_exit_code(photos, one_by_one, tmp_path, capsys):
    d, names = photos
    code = run(["measure", str(d), str(d / "missing.png"), "--results", str(tmp_path / "r.csv"), "--json",
                "--n-boot", "20"])
    out, err = capsys.readouterr()
    assert code == 1  # some failed
    rows = json.loads(out)
    assert len(rows) == 20 and {r["source"] for r in rows} == set(names)
    failed = [r for r in rows if r["status"] == "failed"]
    assert all(line.startswith("crackvision: error: ") for line in err.splitlines()[:-1])
    assert len(err.splitlines()) == len(failed) + 1 and "Traceback" not in err
    assert "20 measured, 0 skipped" in err.splitlines()[-1]
    ok = next(r for r in rows if r["status"] == "ok")
    assert ok["n"] == float(one_by_one[ok["source"]][1]["n"])


@pytest.mark.parametrize("argv, message", [
    (["--results", "{t}/r.csv", "--geojson", "{t}/c.geojson"], "--outputs DIR"),
    (["--overlays"], "give --outputs DIR"),
    (["--jobs", "0"], "positive number of worker processes"),
    (["--jobs", "2", "--scheduler", "tcp://127.0.0.1:8786"], "not both"),
    (["--scheduler", "nonsense"], "cannot be reached"),
    (["--results", "{t}/r.txt"], "ending in .csv"),
    (["--results", "{photo}"], "destroy the input"),
    (["--outputs", "{dir}"], "the input"),
    (["--outputs", "{dir}/sub"], "inside the input"),
])
def test_cli_batch_bad_options(photos, tmp_path, capsys, argv, message):
    d, names = photos
    raw = " ".join(argv)
    argv = [a.format(t=tmp_path, photo=names[0], dir=d) for a in argv]
    before = sorted(os.listdir(d))
    code = run(["measure", (str(d) if "{dir}/sub" in raw else names[0]), *argv])
    out, err = capsys.readouterr()
    assert code in (1, 2) and message in err and len(err.splitlines()) == 1 and out == ""
    assert sorted(os.listdir(d)) == before


def test_cli_unreachable_scheduler(photos, tmp_path, capsys, monkeypatch):
    d, names = photos
    monkeypatch.setattr(engine, "CONNECT_TIMEOUT", 1.0)
    code = run(["measure", names[0], "--scheduler", "tcp://127.0.0.1:9", "--results", str(tmp_path / "r.csv")])
    out, err = capsys.readouterr()
    assert code == 1 and "cannot be reached" in err and len(err.splitlines()) == 1
    assert [r for r in _file_rows(tmp_path / "r.csv")] == []  # the table made, nothing lost or half-written


def test_cli_foreign_results_file(photos, tmp_path, capsys):
    d, names = photos
    p = tmp_path / "r.csv"
    p.write_text("a,b\n1,2\n")
    code = run(["measure", names[0], "--results", str(p)])
    out, err = capsys.readouterr()
    assert code == 1 and "not a results table" in err and len(err.splitlines()) == 1
    assert p.read_text() == "a,b\n1,2\n"


def test_one_photo_imports_no_dask(photos):
    d, names = photos
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "crackvision", "measure", names[1],
                           "--n-boot", "0"], capture_output=True, text=True, env=_env(), cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr[-500:]
    assert "dask" not in proc.stderr and "distributed" not in proc.stderr


@pytest.mark.slow
def test_cli_jobs_two_and_killed_command_resumes(photos, one_by_one, tmp_path):
    """--jobs 2 starts its own LocalCluster; a command killed (SIGKILL) mid-batch loses no row, and the same
    command again measures only the rest."""
    d, names = photos
    results = tmp_path / "r.csv"
    cmd = [sys.executable, "-m", "crackvision", "measure", str(d), str(d / "missing.png"), "--results",
           str(results), "--n-boot", "20"]
    proc = subprocess.Popen(cmd, env=_env(), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and (not results.exists() or len(results.read_text().splitlines()) < 5):
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    held = len(_file_rows(results))
    assert 4 <= held < 20
    done = subprocess.run(cmd + ["--jobs", "2"], env=_env(), cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stderr[-500:]
    assert f"{20 - held} measured, {held} skipped" in done.stderr.splitlines()[-1]
    assert "LocalCluster of 2 workers" in done.stderr
    rows = _file_rows(results)
    assert len(rows) == 20 == len({r["source"] for r in rows})
    _check_rows(rows, one_by_one)
