"""Helpers shared by the validation scripts: output folder, CSV, timing, arguments."""

from __future__ import annotations

import argparse
import csv
import os
import platform
import time
from pathlib import Path

RESULTS = Path(__file__).parent / "results"


def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--quick", action="store_true", help="a reduced run for CI (seconds)")
    p.add_argument("--out", type=Path, default=RESULTS, help=f"output folder ({RESULTS})")
    return p


def write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {path}")


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def machine() -> str:
    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}"
    )


def timed(fn, *args, repeat: int = 5, **kw):
    """Median wall time of ``repeat`` calls and the last result."""
    ts = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn(*args, **kw)
        ts.append(time.perf_counter() - t)
    ts.sort()
    return ts[len(ts) // 2], out
