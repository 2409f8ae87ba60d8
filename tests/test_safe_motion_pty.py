"""The first-minute paths end to end: ``robokin move`` and ``robokin sim-bus --trace`` in two processes on a pty;
the goal stream is read from the trace (what the servos received, on the simulator's own clock) and the servos
with the unchanged SDK. The host process is stopped (SIGSTOP/SIGCONT), interrupted (SIGINT) and loses its port
(sim-bus killed) mid-move."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

import robokin
from drivers.bus import DynamixelBus
from drivers.control_table import Register
from robokin.session import joint_limits, joint_mappings
from tests.conftest import CONFIGS, ROOT
from tests.motion_checks import TICK_RAD, rounding_allowance, trace_goal_stream, windowed
from tests.test_cli_bus import sim_bus_process
from tests.trace_helpers import load_trace

OMX = CONFIGS / "openmanipulator_x.yaml"
GUARD_S = 60.0
"""Hang guards only (a wedged subprocess fails the test instead of the suite): never a timing assertion."""


@contextmanager
def served(tmp_path) -> Iterator[tuple[Path, str, subprocess.Popen]]:
    """``robokin sim-bus`` in a child process with a trace file: (trace path, link, process)."""
    link, trace = str(tmp_path / "omx"), tmp_path / "trace.jsonl"
    with sim_bus_process(link, "--trace", str(trace)) as proc:
        yield trace, link, proc


def start_move(link: str, *target: str, extra: tuple[str, ...] = ()) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "robokin", "move", str(OMX), *target, "--port", link, *extra],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def goals_seen(trace: Path) -> int:
    return sum(1 for r in load_trace(trace) if r["inst"] == "SYNC_WRITE" and r["address"] == 116)


def wait_for_motion(trace: Path, proc: subprocess.Popen, goals: int = 20) -> None:
    """Until the servos have received ``goals`` streamed goals (watched on the bus trace)."""
    deadline = time.monotonic() + GUARD_S
    while time.monotonic() < deadline and proc.poll() is None:
        if goals_seen(trace) >= goals:
            return
        time.sleep(0.02)
    raise AssertionError(f"no motion seen: {proc.communicate()[1]}")


def problem_lines(err: str) -> list[str]:
    """stderr without the connect check's one line of what it set up."""
    return [ln for ln in err.strip().splitlines() if not ln.startswith("robokin move: set ")]


def mappings():
    return joint_mappings(robokin.load_arm_spec(OMX))


def limits():
    spec = robokin.load_arm_spec(OMX)
    return joint_limits(spec, joint_mappings(spec))


def assert_stream_within_limits(trace: Path) -> tuple[np.ndarray, np.ndarray]:
    t, q = trace_goal_stream(load_trace(trace), mappings())
    v, a = windowed(t, q)
    dv, da = rounding_allowance()
    v_max, a_max = limits()
    assert np.all(v <= v_max * 1.05 + dv), (v, v_max)
    assert np.all(a <= a_max * 1.1 + da), (a, a_max)
    return t, q


def test_sigstop_mid_move_resumes_without_a_burst(tmp_path):
    with served(tmp_path) as (trace, link, _):
        proc = start_move(link, "150", "-150", "80", extra=("--duration", "3"))
        wait_for_motion(trace, proc, goals=60)
        proc.send_signal(signal.SIGSTOP)
        time.sleep(0.3)  # the host is stopped this long (the stall itself, not an assertion)
        proc.send_signal(signal.SIGCONT)
        out, err = proc.communicate(timeout=GUARD_S)
        assert proc.returncode == 0, err
        t, q = assert_stream_within_limits(trace)  # no burst after the stall, inside the limits throughout
        assert np.diff(t).max() >= 0.25  # the stall reached the servos as a pause in the stream


def test_ctrl_c_near_peak_velocity_decelerates_inside_the_limits_and_holds(tmp_path):
    with served(tmp_path) as (trace, link, _):
        proc = start_move(link, "150", "-150", "80", extra=("--duration", "3"))
        wait_for_motion(trace, proc, goals=120)  # about 1.2 s in: near the peak of the minimum-jerk profile
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=GUARD_S)
        assert proc.returncode == 130, err
        assert "decelerated and holds" in err and "Traceback" not in err and len(problem_lines(err)) == 1
        t, q = assert_stream_within_limits(trace)
        assert np.all(np.abs(q[-1] - q[-2]) <= 1.5 * TICK_RAD)  # at rest when the stream ended
        m = mappings()
        with DynamixelBus(link) as bus:  # what the servos say, read with the unchanged SDK
            assert [bus.read(mi.servo_id, Register.TORQUE_ENABLE) for mi in m] == [1, 1, 1, 1]
            assert [bus.read(mi.servo_id, Register.GOAL_POSITION) for mi in m] == [mi.to_ticks(v)
                                                                                  for mi, v in zip(m, q[-1])]
        arm = robokin.load_arm(OMX)
        assert np.linalg.norm(arm.fk(q[-1])[:3, 3] * 1000 - [150, -150, 80]) > 20  # stopped on the way


def test_the_bus_dying_mid_move_is_one_line_and_exit_1(tmp_path):
    with served(tmp_path) as (trace, link, bus_proc):
        proc = start_move(link, "150", "-150", "80", extra=("--duration", "3"))
        wait_for_motion(trace, proc, goals=30)
        bus_proc.kill()  # the adapter is gone: the host's port now fails with EIO
        bus_proc.wait(timeout=GUARD_S)
        out, err = proc.communicate(timeout=GUARD_S)
        assert proc.returncode == 1, err
        assert "Traceback" not in err and len(problem_lines(err)) == 1, err
        assert "lost the bus mid-move" in err and link in err


@pytest.mark.parametrize("rate", ["0", "-5", "nan"])
def test_home_refuses_a_bad_rate(rate, capsys):
    from robokin.cli import run

    assert run(["home", str(OMX), "--sim", "--rate", rate]) == 2
    err = capsys.readouterr().err
    assert "--rate must be a number > 0" in err and len(err.strip().splitlines()) == 1
