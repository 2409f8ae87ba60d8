"""Where the test suite's time goes: a pytest plugin that records, per test, the CPU of the worker process and of
the child processes it reaped (``getrusage``) against the test's wall time, and a summary of those records.

    PYTHONPATH=tools ROBOKIN_CPU_PROFILE=/tmp/prof .venv/bin/python -m pytest -p pytest_cpu_profile -n 4
    python3 tools/pytest_cpu_profile.py /tmp/prof          # totals and the 25 heaviest tests

A test's wall time well above its CPU is time spent waiting in real time (simulated buses, child processes): the
reason ``tools/dev.py test`` runs two workers per core. Figures: BENCHMARKS.md "The test suite".
"""

from __future__ import annotations

import os
import resource
import sys
import time
from pathlib import Path


def _cpu_s() -> tuple[float, float]:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, children.ru_utime + children.ru_stime


try:
    import pytest
except ImportError:  # the summary needs no pytest
    pytest = None

if pytest is not None:
    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(item, nextitem):
        own0, children0 = _cpu_s()
        t0 = time.perf_counter()
        yield
        own1, children1 = _cpu_s()
        out = Path(os.environ.get("ROBOKIN_CPU_PROFILE", "cpu-profile"))
        out.mkdir(parents=True, exist_ok=True)
        with open(out / f"tests.{os.getpid()}", "a", encoding="utf-8") as f:
            f.write(f"{own1 - own0:.3f} {children1 - children0:.3f} {time.perf_counter() - t0:.3f} {item.nodeid}\n")


def summary(folder: Path, top: int = 25) -> str:
    rows = []
    for path in sorted(folder.glob("tests.*")):
        for line in path.read_text(encoding="utf-8").splitlines():
            own, children, wall, nodeid = line.split(" ", 3)
            rows.append((float(own), float(children), float(wall), nodeid))
    if not rows:
        return f"no records in {folder}"
    own, children, wall = (sum(r[i] for r in rows) for i in range(3))
    lines = [f"{len(rows)} tests: CPU {own + children:.0f} s (workers {own:.0f} s, their children {children:.0f} s), "
             f"wall in tests {wall:.0f} s", "", "  CPU s  wall s  test"]
    for r in sorted(rows, key=lambda r: r[0] + r[1], reverse=True)[:top]:
        lines.append(f"{r[0] + r[1]:7.1f} {r[2]:7.1f}  {r[3]}")
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python3 tools/pytest_cpu_profile.py FOLDER   (the ROBOKIN_CPU_PROFILE of a run)")
    print(summary(Path(sys.argv[1])))
