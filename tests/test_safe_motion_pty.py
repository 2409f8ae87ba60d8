"""The first-minute paths end to end: ``robokin move`` in a subprocess on a pty served by a simulated bus in this
process, so the goal stream is read from what the servos received, on the simulator's own clock. The host
process is stopped (SIGSTOP/SIGCONT), interrupted (SIGINT) and loses its port (the bus dies) mid-move."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

import robokin
from drivers.control_table import Register
from drivers.sim.bus import Clock
from drivers.sim.pty_server import PtyServer, raise_priority
from robokin.session import joint_limits, joint_mappings
from robokin.simulated import sim_bus_for
from tests.conftest import CONFIGS, ROOT
from tests.motion_checks import TICK_RAD, goal_stream, rounding_allowance, windowed

OMX = CONFIGS / "openmanipulator_x.yaml"
GUARD_S = 60.0
"""Hang guards only (a wedged subprocess fails the test instead of the suite): never a timing assertion."""


@contextmanager
def served(tmp_path) -> Iterator[tuple[object, str, PtyServer]]:
    sim = sim_bus_for(robokin.load_arm_spec(OMX), clock=Clock(1.0))
    link = str(tmp_path / "omx")
    server = PtyServer(sim, link)

    def serve() -> None:
        raise_priority()  # this thread only, as robokin sim-bus does for its process
        server.serve_forever()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield sim, link, server
    finally:
        server.stop()
        thread.join(timeout=2)
        server.close()


def start_move(link: str, *target: str, extra: tuple[str, ...] = ()) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "robokin", "move", str(OMX), *target, "--port", link, *extra],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_motion(sim, proc: subprocess.Popen, goals: int = 20) -> None:
    """Until the servos have received ``goals`` streamed goals (watched on the simulator's log)."""
    deadline = time.monotonic() + GUARD_S
    while time.monotonic() < deadline and proc.poll() is None:
        if sum(1 for ins in list(sim.log) if ins.inst == 0x83 and ins.params[:2] == b"\x74\x00") >= goals:
            return
        time.sleep(0.01)
    raise AssertionError(f"no motion seen: {proc.communicate()[1]}")


def problem_lines(err: str) -> list[str]:
    """stderr without the connect check's one line of what it set up."""
    return [ln for ln in err.strip().splitlines() if not ln.startswith("robokin move: set ")]


def mappings():
    return joint_mappings(robokin.load_arm_spec(OMX))


def limits():
    spec = robokin.load_arm_spec(OMX)
    return joint_limits(spec, joint_mappings(spec))


def assert_stream_within_limits(sim) -> tuple[np.ndarray, np.ndarray]:
    t, q = goal_stream(sim, mappings())
    v, a = windowed(t, q)
    dv, da = rounding_allowance()
    v_max, a_max = limits()
    assert np.all(v <= v_max * 1.05 + dv), (v, v_max)
    assert np.all(a <= a_max * 1.1 + da), (a, a_max)
    return t, q


def test_sigstop_mid_move_resumes_without_a_burst(tmp_path):
    with served(tmp_path) as (sim, link, _):
        proc = start_move(link, "150", "-150", "80", extra=("--duration", "3"))
        wait_for_motion(sim, proc, goals=60)
        proc.send_signal(signal.SIGSTOP)
        time.sleep(0.3)  # the host is stopped this long (the stall itself, not an assertion)
        proc.send_signal(signal.SIGCONT)
        out, err = proc.communicate(timeout=GUARD_S)
        assert proc.returncode == 0, err
        t, q = assert_stream_within_limits(sim)  # no burst after the stall, inside the limits throughout
        assert np.diff(t).max() >= 0.25  # the stall reached the servos as a pause in the stream


def test_ctrl_c_near_peak_velocity_decelerates_inside_the_limits_and_holds(tmp_path):
    with served(tmp_path) as (sim, link, _):
        proc = start_move(link, "150", "-150", "80", extra=("--duration", "3"))
        wait_for_motion(sim, proc, goals=120)  # about 1.2 s in: near the peak of the minimum-jerk profile
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=GUARD_S)
        assert proc.returncode == 130, err
        assert "decelerated and holds" in err and "Traceback" not in err and len(problem_lines(err)) == 1
        t, q = assert_stream_within_limits(sim)
        assert np.all(np.abs(q[-1] - q[-2]) <= 1.5 * TICK_RAD)  # at rest when the stream ended
        assert all(s.get(Register.TORQUE_ENABLE) == 1 for s in sim.servos)
        m = mappings()
        assert [s.get(Register.GOAL_POSITION) for s in sim.servos] == [mi.to_ticks(v) for mi, v in zip(m, q[-1])]
        arm = robokin.load_arm(OMX)
        assert np.linalg.norm(arm.fk(q[-1])[:3, 3] * 1000 - [150, -150, 80]) > 20  # stopped on the way


def test_the_bus_dying_mid_move_is_one_line_and_exit_1(tmp_path):
    with served(tmp_path) as (sim, link, server):
        proc = start_move(link, "150", "-150", "80", extra=("--duration", "3"))
        wait_for_motion(sim, proc, goals=30)
        server.stop()
        time.sleep(0.1)  # let the serving loop leave select() before its pty goes
        server.close()  # the adapter is gone: the host's port now fails with EIO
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
