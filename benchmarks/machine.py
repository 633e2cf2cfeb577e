"""What machine a benchmark ran on, for the line every measurement table names (its CPU model, cores, load).

Imported by the benchmark scripts (run as ``python benchmarks/X.py``, so this folder is on ``sys.path``).
"""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what ``platform`` knows."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return model


def machine() -> str:
    """``"<CPU model>, <N> cores"``."""
    return f"{cpu_model()}, {os.cpu_count()} cores"


def load() -> str:
    """The 1, 5 and 15 minute load averages, ``"n/a"`` where the system has none."""
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"
