"""Writing a simulation run to a directory, atomically.

:func:`write_run` writes everything into a temporary directory beside the
target and renames it into place at the end, so a run directory is either
complete or absent:

- ``trajectory.csv``: one row per cycle (row 0 is the initial mosaic), written
  and read by :mod:`crackvision.trajectory` (the columns of
  :data:`sim.run.TRAJECTORY_COLUMNS`, the junction-angle histogram, ``units``
  and ``schema_version``);
- ``run.json``: the parameters (with the RNG seed and the package version),
  whether the run converged and why it stopped, the fits Q = α λ^(−β) of
  Q = E, ε and ε̂ (``fits``: α, β, R² and the cycles fitted), the first and last rows;
- ``initial.geojson``, ``final.geojson`` and ``snapshots/cycle_NNNNN.geojson``;
- ``nodes.npz``: the node positions of every cycle whose metrics were recorded
  (cycle 0 and the last always) and the run's T2 events,
  :func:`crackvision.io.write_node_history`; the mosaic after cycle t is the
  initial mosaic after the events up to t (:func:`crackvision.topology.replay`)
  ``with_nodes`` of its row (:func:`crackvision.io.read_run_history` reads it back);
- ``mosaics.png``, ``angles.png``, ``metrics.png``, ``trajectory.png``,
  ``energy.png`` and, when asked, ``evolution.gif``.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from crackvision.errors import InputFileError
from crackvision.io import usual_permissions, write_mosaic, write_node_history
from crackvision.trajectory import write_trajectory

from . import plots
from .run import SimulationResult

__all__ = ["write_run", "check_run_directory", "write_trajectory_csv", "write_animation"]

MAX_GIF_FRAMES = 100


def write_trajectory_csv(result: SimulationResult, path) -> Path:
    """Write the trajectory, one row per cycle (:func:`crackvision.trajectory.write_trajectory`)."""
    initial = getattr(result, "initial", None)
    return write_trajectory(path, result.trajectory, angle_counts=result.angle_counts,
                            angle_bin_edges=result.angle_bin_edges, units="1" if initial is None else initial.units)


def write_animation(result: SimulationResult, path, *, max_frames: int = MAX_GIF_FRAMES, fps: int = 8) -> Path:
    """Write a GIF of the snapshots (at most `max_frames`, evenly spaced; the last is always shown)."""
    from matplotlib.animation import PillowWriter

    path = Path(path)
    frames = result.snapshots
    if len(frames) > max_frames:
        pick = np.unique(np.linspace(0, len(frames) - 1, max_frames).round().astype(int))
        frames = [frames[i] for i in pick]
    fig = plots.new_figure(5, 5)
    ax = fig.subplots()
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi=80):
        for cycle, m in frames:
            ax.clear()
            plots.draw_mosaic(ax, m, interior_fill=False)
            ax.set_title(f"cycle {cycle}", fontsize=10)
            writer.grab_frame()
    return path


def check_run_directory(out_dir) -> Path:
    """Raise :class:`InputFileError` unless `out_dir` can be created (absent or empty; missing parents are made)."""
    out = Path(out_dir)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputFileError(f"{out} already exists and is not empty: choose another --out or remove it")
    parent = out.parent if str(out.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise InputFileError(f"cannot write {out}: {parent} is a file, not a folder")
    return out


def write_run(result: SimulationResult, out_dir, *, animate: bool = False, snapshots: bool = True,
              figures: bool = True) -> Path:
    """Write a run directory atomically (see the module notes for its contents).

    Parameters
    ----------
    result : SimulationResult
    out_dir : str or Path
        The directory to create. It must not exist, or be empty.
    animate : bool
        Also write ``evolution.gif`` from the snapshots.
    snapshots : bool
        Write ``snapshots/cycle_NNNNN.geojson`` for the intermediate snapshots.
    figures : bool
        Write the PNG figures.

    Returns
    -------
    Path of the directory.

    Raises
    ------
    InputFileError
        If `out_dir` exists and is not an empty directory, or its parent is a file.
    """
    out = check_run_directory(out_dir)
    parent = out.parent if str(out.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)  # like mkdir -p: the run directory itself is created last
    except OSError as exc:
        raise InputFileError(f"cannot write {out}: {exc.strerror or exc}") from None
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=parent))
    except OSError as exc:
        raise InputFileError(f"cannot write {out}: {exc.strerror or exc}") from None
    usual_permissions(tmp, directory=True)
    try:
        files = ["trajectory.csv", "initial.geojson", "final.geojson", "nodes.npz"]
        write_trajectory_csv(result, tmp / "trajectory.csv")
        frame = result.parameters.get("frame", "cartesian")
        write_mosaic(result.initial, tmp / "initial.geojson", frame=frame)
        write_mosaic(result.final, tmp / "final.geojson", frame=frame)
        write_node_history(tmp / "nodes.npz", result.node_cycles, result.node_positions, events=result.events)
        inner = [(c, m) for c, m in result.snapshots if 0 < c < result.n_cycles]
        if snapshots and inner:
            (tmp / "snapshots").mkdir()
            for c, m in inner:
                write_mosaic(m, tmp / "snapshots" / f"cycle_{c:05d}.geojson", frame=frame)
            files.append("snapshots/")
        if figures:
            for name, make in (("mosaics.png", plots.figure_mosaics), ("angles.png", plots.figure_angle_histograms),
                               ("metrics.png", plots.figure_metrics), ("trajectory.png", plots.figure_trajectory),
                               ("energy.png", plots.figure_energy)):
                make(result).savefig(tmp / name)
                files.append(name)
        if animate:
            write_animation(result, tmp / "evolution.gif")
            files.append("evolution.gif")
        summary = result.summary()
        summary["files"] = ["run.json"] + files
        with open(tmp / "run.json", "w", encoding="utf-8") as f:
            json.dump(summary, f, indent=2, allow_nan=False)
        if out.exists():
            out.rmdir()  # empty, checked above
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out
