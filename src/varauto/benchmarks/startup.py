"""Start-up of the command line: ``varauto --help`` against importing its three libraries.

Target (issue 8): ``varauto --help`` within 4x of ``python -c "import typer, rich, numpy"``.
Both run as fresh interpreters, interleaved ``repeats`` times; medians are reported.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from typing import Any

from varauto.benchmarks import machine_info

TARGET_RATIO = 4.0

COMMANDS = {
    "baseline": [sys.executable, "-c", "import typer, rich, numpy"],
    "help": [sys.executable, "-m", "varauto", "--help"],
}


def _once(argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True)
    return time.perf_counter() - start


def run(repeats: int = 7) -> dict[str, Any]:
    """Median wall time of each command over ``repeats`` interleaved runs, and their ratio."""
    times: dict[str, list[float]] = {name: [] for name in COMMANDS}
    for _ in range(repeats):
        for name, argv in COMMANDS.items():
            times[name].append(_once(argv))
    medians = {name: statistics.median(v) for name, v in times.items()}
    ratio = medians["help"] / medians["baseline"]
    return {
        "benchmark": "startup",
        "machine": machine_info(),
        "repeats": repeats,
        "baseline_s": medians["baseline"],
        "help_s": medians["help"],
        "ratio": ratio,
        "target_ratio": TARGET_RATIO,
        "met": ratio <= TARGET_RATIO,
    }
