"""Batch measure (issue 16): rows equal one-by-one measure, on a cluster of two worker processes, through a
worker's death, an interrupted batch resumed, and bad input in a batch."""

from __future__ import annotations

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
from crackvision.batch import METRIC_COLUMNS, ResultsTable, expand_sources, measure_batch, \
    result_row
from cli_helpers import results_file_rows, run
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


def test_cluster_rows_equal_one_by_one(photos, one_by_one, cluster, tmp_path):
    d, names = photos
    seen = []
    b = measure_batch([d, d / "missing.png"], results=tmp_path / "r.csv", scheduler=cluster.scheduler_address,
                      progress=lambda done, total, s: seen.append((done, total)), **OPTIONS)
    assert b.where == cluster.scheduler_address
    assert (b.measured, b.skipped, b.failed) == (20, 0, sum(s != "ok" for s, _ in one_by_one.values()))
    _check_rows(b.rows, one_by_one)
    _check_rows(results_file_rows(tmp_path / "r.csv"), one_by_one)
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
    rows = results_file_rows(tmp_path / "r.csv")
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
    assert len(results_file_rows(results)) == 6
    with open(results, "a", encoding="utf-8") as f:  # a crash in the middle of writing the 7th row
        f.write(names[6] + ",abc,photo,balanced,au")
    measured = []
    b = measure_batch(names, results=results, progress=lambda k, t, s: measured.append(s), **OPTIONS)
    assert (b.measured, b.skipped) == (14, 6)
    first = {r["source"] for r in results_file_rows(results)[:6]}
    assert set(measured) - {""} == set(names) - first  # only the rest was measured
    rows = results_file_rows(results)
    assert len(rows) == 20 == len({r["source"] for r in rows})
    _check_rows(rows, one_by_one)
    # the same command once more: nothing to do
    again = measure_batch(names, results=results, **OPTIONS)
    assert (again.measured, again.skipped) == (0, 20) and len(results_file_rows(results)) == 20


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
    assert len(results_file_rows(results)) == 3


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
    assert [r for r in results_file_rows(tmp_path / "r.csv")] == []  # the table made, nothing lost or half-written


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
    held = len(results_file_rows(results))
    assert 4 <= held < 20
    done = subprocess.run(cmd + ["--jobs", "2"], env=_env(), cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stderr[-500:]
    assert f"{20 - held} measured, {held} skipped" in done.stderr.splitlines()[-1]
    assert "LocalCluster of 2 workers" in done.stderr
    rows = results_file_rows(results)
    assert len(rows) == 20 == len({r["source"] for r in rows})
    _check_rows(rows, one_by_one)


def _png_declaring(path, width, height):
    """A valid PNG header declaring width x height grey pixels, with an empty image stream: 65 bytes on disk."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    Path(path).write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
                           + chunk(b"IDAT", zlib.compress(b"")) + chunk(b"IEND", b""))


def test_huge_images_are_failed_rows_without_decoding(photos, one_by_one, tmp_path, monkeypatch):
    """A PNG declaring 10^10 pixels (65 bytes on disk) is refused from its header by --max-pixels: a failed row
    naming the limit, no decoding (the decoders are made to fail here), and the batch goes on."""
    import PIL.ImageFile

    d, names = photos
    huge = tmp_path / "huge.png"
    _png_declaring(huge, 100_000, 100_000)
    assert huge.stat().st_size < 100
    b = measure_batch([huge, names[1]], results=tmp_path / "r.csv", **OPTIONS)  # the default limit, 10^8
    assert [r["status"] for r in b.rows] == ["failed", "ok"] and b.failed == 1
    assert str(huge) in b.rows[0]["error"] and "exceeds the limit of 100 megapixels" in b.rows[0]["error"]
    assert "--max-pixels" in b.rows[0]["error"]
    _check_rows([b.rows[1]], {names[1]: one_by_one[names[1]]})

    def no_decoding(*args, **kwargs):
        raise AssertionError("an image was decoded")

    monkeypatch.setattr(cv2, "imread", no_decoding)
    monkeypatch.setattr(PIL.ImageFile.ImageFile, "load", no_decoding)
    side = 200 * 200  # the photos' pixels: a limit below them refuses them all from their headers
    b = measure_batch([huge, names[0], names[1]], max_pixels=side - 1, **OPTIONS)
    assert [r["status"] for r in b.rows] == ["failed"] * 3
    assert all("exceeds the limit" in r["error"] for r in b.rows)
    assert all(r["max_pixels"] == str(side - 1) for r in b.rows)


def test_cli_huge_image_in_a_batch(photos, tmp_path, capsys):
    d, names = photos
    huge = tmp_path / "huge.png"
    _png_declaring(huge, 50_000, 50_000)
    code = run(["measure", huge, names[1], "--results", tmp_path / "r.csv", "--n-boot", "0", "--max-pixels",
                "1000000"])
    out, err = capsys.readouterr()
    assert code == 1 and "Traceback" not in err
    errors = [line for line in err.splitlines() if line.startswith("crackvision: error: ")]
    assert len(errors) == 1 and str(huge) in errors[0] and "megapixels" in errors[0]
    assert "1 failed" in err.splitlines()[-1]
    assert [r["status"] for r in results_file_rows(tmp_path / "r.csv")] == ["failed", "ok"]


def test_retry_failed_replaces_the_failed_rows(photos, one_by_one, tmp_path):
    """A failed row with the photo's own hash and parameters (as a worker's death or a full disk leaves it) is
    skipped by a re-run, and measured again with retry_failed, its row replaced in place; the others stay."""
    from crackvision.batch import _failed_row, content_hash

    d, names = photos
    srcs = names[:3]
    results = tmp_path / "r.csv"
    table = ResultsTable(results)
    table.append(_failed_row(srcs[0], content_hash(srcs[0]), OPTIONS, "killed 4 worker processes"))
    assert measure_batch(srcs, results=results, **OPTIONS).measured == 2
    again = measure_batch(srcs, results=results, **OPTIONS)
    assert (again.measured, again.skipped, again.skipped_failed, again.retried) == (0, 3, 1, 0)
    assert results_file_rows(results)[0]["status"] == "failed"
    b = measure_batch(srcs, results=results, retry_failed=True, **OPTIONS)
    assert (b.measured, b.skipped, b.retried, b.failed) == (1, 2, 1, 0)
    rows = results_file_rows(results)
    assert [r["source"] for r in rows] == srcs  # replaced in its place, nothing twice
    _check_rows(rows, {s: one_by_one[s] for s in srcs})
    # a still failing source is measured again, its new row replaces the old
    missing = str(d / "missing.png")
    measure_batch([missing], results=results, **OPTIONS)
    b = measure_batch([missing], results=results, retry_failed=True, **OPTIONS)
    assert (b.retried, b.failed) == (1, 1) and len(results_file_rows(results)) == 4


def test_an_interrupted_retry_keeps_the_later_row(photos, tmp_path):
    """Between the new row's append and the rewrite of the table, the file holds both rows: the later counts, and
    the next batch on the table rewrites it with one row per key."""
    from crackvision.batch import _failed_row

    d, names = photos
    results = tmp_path / "r.csv"
    ok = measure_batch(names[:1], results=results, **OPTIONS).rows[0]
    lines = results.read_text().splitlines()
    results.write_text(lines[0] + "\n")  # the header: a table whose photo failed
    ResultsTable(results).append(_failed_row(names[0], ok["hash"], OPTIONS, "a disk was full"))
    results.write_text(results.read_text() + lines[1] + "\n")  # the retried row appended, no rewrite yet
    assert len(results_file_rows(results)) == 2
    held = ResultsTable(results)
    assert [r["status"] for r in held.rows] == ["ok"] and held.superseded == 1
    b = measure_batch(names[:1], results=results, **OPTIONS)
    assert (b.skipped, b.measured) == (1, 0)
    assert [r["status"] for r in results_file_rows(results)] == ["ok"]


def test_cli_retry_failed(photos, tmp_path, capsys):
    d, names = photos
    code = run(["measure", names[0], "--retry-failed", "--n-boot", "0"])
    err = capsys.readouterr().err
    assert code == 1 and "give --results" in err and len(err.splitlines()) == 1
    results = tmp_path / "r.csv"
    assert run(["measure", d / "missing.png", "--results", results]) == 1
    capsys.readouterr()
    assert run(["measure", d / "missing.png", "--results", results]) == 1
    err = capsys.readouterr().err
    assert "0 measured, 1 skipped" in err and "--retry-failed measures them again" in err
    assert run(["measure", d / "missing.png", "--results", results, "--retry-failed"]) == 1
    err = capsys.readouterr().err
    assert "1 measured, 0 skipped, 1 failed" in err and "measured again, their rows replaced" in err
    assert len(results_file_rows(results)) == 1
