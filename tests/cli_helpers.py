"""Helpers for the tests of the command line: run it in this process or in its own, read its one error line."""

from __future__ import annotations

import csv
import subprocess
import sys

from crackvision.cli import main


def run(argv):
    """Run the CLI in-process; return the exit code."""
    try:
        return main([str(a) for a in argv])
    except SystemExit as exc:
        return exc.code


def one_error_line(err: str, prefix: str = "crackvision: error: ") -> str:
    """The single line of `err`, asserting that it is one line with `prefix`, no traceback and no warning."""
    lines = err.splitlines()
    assert len(lines) == 1 and err.endswith("\n") and lines[0].startswith(prefix), err
    assert "Traceback" not in err and "Warning" not in err
    return lines[0]


def console(args, **kwargs):
    """The CLI in its own process, with the warnings filters a user has (not pytest's)."""
    if "stdout" not in kwargs and "stderr" not in kwargs:
        kwargs.setdefault("capture_output", True)
    kwargs = {"text": True, "check": False, **kwargs}
    return subprocess.run([sys.executable, "-c", "import sys; from crackvision.cli import main; sys.exit(main())",
                           *map(str, args)], **kwargs)


def feature_collection(rings):
    """A hand-traced GeoJSON FeatureCollection of polygon cells (rings without the closing point)."""
    return {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [list(r) + [r[0]]]}}
        for r in rings]}


def unit_squares(k):
    """The rings of a k x k grid of unit squares."""
    return [[[i, j], [i + 1, j], [i + 1, j + 1], [i, j + 1]] for i in range(k) for j in range(k)]


def results_file_rows(path) -> list[dict]:
    """Every row of a batch results table as written, duplicates kept (``ResultsTable.rows`` keeps one row per
    key), after checking its header is :data:`crackvision.batch.RESULT_COLUMNS`."""
    from crackvision.batch import RESULT_COLUMNS

    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == RESULT_COLUMNS
    return [dict(zip(RESULT_COLUMNS, r)) for r in rows[1:]]
