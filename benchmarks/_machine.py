"""The machine a benchmark ran on, for the tables' headers (shared by the benchmark scripts)."""

from __future__ import annotations

import os
import platform


def cpu_model() -> str:
    """The CPU model from /proc/cpuinfo, or 'unknown CPU'."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def machine_line(**versions: str) -> str:
    """'N CPUs (nproc), MODEL, Python X' followed by the given library versions."""
    extra = "".join(f", {name} {v}" for name, v in versions.items())
    return f"{os.cpu_count()} CPUs (nproc), {cpu_model()}, Python {platform.python_version()}{extra}"
