"""tools/soak.py end to end, briefly: a real `robokin sim-bus` subprocess on a pty, two moves, its JSON report."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from tests.conftest import ROOT

SOAK = ROOT / "tools" / "soak.py"


def run_soak(*argv: str) -> subprocess.CompletedProcess:
    """tools/soak.py in a child; the pure-Python IK (ROBOKIN_COMPILED=0) spares two moves the kernel's load."""
    env = {**os.environ, "ROBOKIN_COMPILED": "0"}
    return subprocess.run([sys.executable, str(SOAK), *argv], capture_output=True, text=True, cwd=ROOT, timeout=300,
                          env=env)


def test_a_short_soak_completes_its_moves_and_reports_them():
    r = run_soak("--moves", "2", "--floor-s", "0.2", "--tracemalloc", "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["moves"] == 2 and report["moves_limit"] == 2
    assert report["cycles"] > 0 and report["host_cycle_intervals"] > 0
    assert 0 <= report["host_cycle_misses"] <= report["host_cycle_intervals"]
    assert sum(report["cycle_histogram"].values()) == report["host_cycle_intervals"]
    goals = report["goal_stream"]  # from sim-bus --trace: every goal the host streamed, as the servos got it
    if report["failed_moves"] == 0:  # every cycle's goal but each move's first; a pair with another packet
        # between them (a barrier READ for a servo owed another reply) is left out, which is rare
        streamed = report["cycles"] - report["moves"]
        assert 0.95 * streamed <= goals["intervals"] <= streamed
    assert report["deadline_misses"] == goals["deadline_misses"] <= goals["intervals"]
    assert len(goals["worst_intervals_ms"]) == min(10, goals["deadline_misses"])
    assert all(ms > 20 for ms in goals["worst_intervals_ms"])
    floor = report["platform_floor"]
    assert floor["sleeps"] == 20 and 0 <= floor["over_2_periods"] <= 20
    assert report["deadline_s"] == 0.02 and report["rate_hz"] == 100
    assert report["failed_moves"] == len(report["failures"]) <= 2
    for f in report["failures"]:  # a failure says what, where and when
        assert f["message"] and f["move"] in (0, 1) and f["cycle"] >= 0
    assert set(report["max_following_error"]) == {"waist_deg", "shoulder_deg", "elbow_deg", "forearm_roll_deg",
                                                  "wrist_angle_deg", "wrist_rotate_deg"} or report["failed_moves"] == 2
    assert report["retries"] >= 0
    mem = report["memory"]
    assert mem["rss_end_kib"] > 0 and "traced_growth_kib" in mem and isinstance(mem["top_growth"], list)
    assert report["extended_mode_set_on"] == []  # sim-bus sets up the ±180° joints in Extended Position mode
    assert report["summary"].startswith("soak ") and "2 moves" in report["summary"]
    assert report["summary"] in r.stderr and "Traceback" not in r.stderr


def test_bad_arguments_exit_2_with_one_line():
    for argv in (["--minutes", "0"], ["--rate", "-5"], ["--moves", "0"], ["--config", "/nonexistent.yaml"],
                 ["--floor-s", "-1"]):
        r = run_soak(*argv)
        assert r.returncode == 2 and "Traceback" not in r.stderr and r.stdout == ""
