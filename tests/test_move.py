"""Moving an arm end to end on the simulator: in-process (--sim) and over a pty (sim-bus + move --port).
Arrival is checked by reading the servos independently; limits from the recorded goal stream."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import robokin
from drivers.bus import DynamixelBus
from drivers.control_table import Register
from robokin.cli import run
from robokin.session.arm_session import MotionError, connect
from tests.conftest import CONFIGS, ROOT
from tests.motion_checks import goal_stream, rounding_allowance, windowed
from tests.test_cli_bus import sim_bus_process

OMX = CONFIGS / "openmanipulator_x.yaml"

SLOW_ARM = """
name: slow_two_link
units: {length: mm, angle: deg}
joints:
  - {name: a, type: revolute, a: 150, limits: [-150, 150], max_velocity: 60, max_acceleration: 120,
     servo: {id: 1, model: XM430-W350}}
  - {name: b, type: revolute, a: 120, limits: [-150, 150], max_velocity: 45, max_acceleration: 90,
     servo: {id: 2, model: XM430-W350}}
"""


def servo_joints(session) -> np.ndarray:
    """Joint values read straight from the simulated servos' memory (not through the session)."""
    sim = session.sim
    return np.array([m.from_ticks(sim.servo(m.servo_id).get(Register.PRESENT_POSITION)) for m in session.mappings])


def test_move_in_process_arrives_and_reports_read_back_position():
    with connect(OMX, sim=True) as session:
        target = np.array([0.2, 0.0, 0.1])
        rep = session.move_to(target)
        assert rep.reached and rep.error_m < 0.002
        q_servos = servo_joints(session)
        np.testing.assert_allclose(rep.joints, q_servos, atol=1e-9)  # reported = what the servos say
        np.testing.assert_allclose(session.arm.fk(q_servos)[:3, 3], target, atol=0.002)
        assert all(session.sim.servo(i).get(Register.TORQUE_ENABLE) == 1 for i in session.ids)
        assert all(session.sim.servo(i).get(Register.RETURN_DELAY_TIME) == 0 for i in session.ids)  # set up
        assert rep.cycles > 10 and len(goal_stream(session.sim, session.mappings)[0]) >= rep.cycles


def test_goal_stream_respects_velocity_and_acceleration_limits(tmp_path):
    cfg = tmp_path / "slow.yaml"
    cfg.write_text(SLOW_ARM)
    v_lim = np.radians([60, 45])
    a_lim = np.radians([120, 90])
    with connect(cfg, sim=True) as session:
        rate = 100.0
        start = session.arm.fk(session.read_joints())[:3, 3]
        # there and back and there: a move whose stream a loaded machine stalled so often that no 0.25 s window
        # sees its peak is inconclusive (every window it has is still checked) and the next one is measured
        for target in (np.array([0.05, 0.2, 0.0]), start, np.array([0.05, 0.2, 0.0])):
            since = len(session.sim.log)
            rep = session.move_to(target, rate_hz=rate)
            assert rep.reached
            t, q = goal_stream(session.sim, session.mappings, since)
            assert len(q) > 50
            v, a = windowed(t, q, 0.25)  # over 250 ms windows of the simulator's own clock
            dv, da = rounding_allowance(0.25)
            # the plan peaks at the limits; packets reach the bus with a few ms of jitter against the host's clock
            assert np.all(v <= v_lim * 1.05 + dv)
            assert np.all(a <= a_lim * 1.1 + da)
            if np.any(v > 0.8 * v_lim) or np.any(a > 0.8 * a_lim):  # the limits bind: the check could fail
                break
        else:
            raise AssertionError("in 3 moves no window free of stalls saw the plan near its limits")
        # synchronised: every joint is halfway at the same waypoint, and all arrive together
        frac = (q - q[0]) / (q[-1] - q[0])
        half = [int(np.argmax(frac[:, j] >= 0.5)) for j in range(2)]
        done = [int(np.argmax(np.abs(q[:, j] - q[-1, j]) < 1e-12)) for j in range(2)]
        assert abs(half[0] - half[1]) <= 1 and abs(done[0] - done[1]) <= 3


@pytest.mark.parametrize("target", [[2.0, 0.0, 0.1], [-0.2, 0.0, 0.1]], ids=["unreachable", "outside-limits"])
def test_bad_targets_move_nothing(target):
    with connect(OMX, sim=True) as session:
        before = len(session.sim.log)
        with pytest.raises(robokin.RobokinError):
            session.move_to(np.array(target))
        writes = [i for i in list(session.sim.log)[before:] if i.inst in (0x03, 0x83, 0x93)]
        assert writes == []  # not one WRITE/SYNC_WRITE/BULK_WRITE: torque never enabled, no goal sent
        assert all(session.sim.servo(i).get(Register.TORQUE_ENABLE) == 0 for i in session.ids)


def test_linear_move_keeps_the_tool_on_the_line():
    with connect(OMX, sim=True) as session:
        p0 = session.tool_position_m()
        target = np.array([0.18, -0.08, 0.12])
        rep = session.move_to(target, linear=True)
        assert rep.reached
        pts = session.arm.fk(goal_stream(session.sim, session.mappings)[1])[:, :3, 3]
        d = target - p0
        d /= np.linalg.norm(d)
        off_line = np.linalg.norm(np.cross(pts - p0, d), axis=1)
        assert off_line.max() < 0.002


@pytest.mark.parametrize("duration_s", [None, 0.01, 3.0])
def test_a_straight_line_across_the_base_axis_is_refused_as_a_change_of_configuration_at_any_duration(duration_s):
    """A line through the waist's axis (x = y = 0) at 150 mm, low enough that the arm cannot reach over: the
    waist would have to turn half a turn at once. Said so whatever the duration (a too short one too), with
    nothing written to the servos."""
    with connect(OMX, sim=True) as session:
        session.move_to(np.array([0.15, 0.05, 0.15]))
        before = len(session.sim.log)
        with pytest.raises(robokin.RobokinError, match=r"needs a change of configuration at 60% of the way "
                                                       r"\(joint 'waist' would jump\)"):
            session.move_to(np.array([-0.1, -0.1 / 3, 0.15]), linear=True, duration_s=duration_s)
        assert [i for i in list(session.sim.log)[before:] if i.inst in (0x03, 0x83, 0x93)] == []


def test_servo_that_stops_answering_mid_move_stops_the_move():
    """The others decelerate along the plan inside the limits (from the goal stream the servos received, on
    the simulator's clock) and hold their last goal."""
    with connect(OMX, sim=True) as session:
        def go_silent(fraction: float) -> None:
            if fraction > 0.4:
                session.sim.faults.silent.add(13)

        with pytest.raises(MotionError, match=r"servo 13 stopped answering mid-move.*decelerated and hold.*reboot"):
            session.move_to(np.array([0.15, 0.1, 0.12]), progress=go_silent)
        session.sim.faults.silent.clear()
        t, q = goal_stream(session.sim, session.mappings)
        v, a = windowed(t, q, 0.25)
        dv, da = rounding_allowance(0.25)
        assert np.all(v <= session.v_max * 1.05 + dv) and np.all(a <= session.a_max * 1.1 + da)
        held = [session.sim.servo(i).get(Register.GOAL_POSITION) for i in (11, 12, 14)]
        last = [session.mappings[k].to_ticks(q[-1, k]) for k in (0, 1, 3)]
        assert held == last  # the last goal of the stop ramp is what they hold


def test_overload_mid_move_reports_the_decoded_alert():
    with connect(OMX, sim=True) as session:
        def overload(fraction: float) -> None:
            if fraction > 0.3 and session.sim.servo(12).torque_on:
                session.sim.servo(12).trip()

        with pytest.raises(MotionError, match=r"servo 12 raised a hardware alert.*overload.*reboot"):
            session.move_to(np.array([0.15, -0.1, 0.12]), progress=overload)


def test_missing_servo_and_no_servos_refused_before_motion(tmp_path):
    with pytest.raises(robokin.ConfigError, match="names no servos"):
        connect(CONFIGS / "ur5.yaml", sim=True)
    link = str(tmp_path / "omx")
    with sim_bus_process(link, "--faults", "silent=14"):
        code = run(["move", str(OMX), "200", "0", "100", "--port", link])
        assert code == 1
        with DynamixelBus(link) as bus:
            assert bus.read(11, Register.TORQUE_ENABLE) == 0


def test_move_over_a_pty_end_to_end(tmp_path):
    link = str(tmp_path / "omx")
    with sim_bus_process(link):
        r = subprocess.run([sys.executable, "-m", "robokin", "move", str(OMX), "180", "60", "90", "--port", link,
                            "--json"], capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert r.returncode == 0, r.stderr
        data = json.loads(r.stdout)
        assert data["reached"] is True and {"reached", "joints", "position", "error", "duration_s"} <= data.keys()
        assert r.stderr == ""  # nothing but the JSON with --json
        # read the servos independently, with the unchanged SDK path, and check by FK
        arm = robokin.load_arm(OMX)
        with DynamixelBus(link) as bus:
            ticks = bus.sync_read(Register.PRESENT_POSITION, [11, 12, 13, 14])
        q = np.array([(ticks[i] - 2048) * 2 * np.pi / 4096 for i in (11, 12, 13, 14)])
        np.testing.assert_allclose(arm.fk(q)[:3, 3] * 1000, [180, 60, 90], atol=2.0)
        np.testing.assert_allclose(data["position"], arm.fk(q)[:3, 3] * 1000, atol=1e-6)
        # pose reads the same
        r = subprocess.run([sys.executable, "-m", "robokin", "pose", str(OMX), "--port", link, "--json"],
                           capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert r.returncode == 0, r.stderr
        np.testing.assert_allclose(json.loads(r.stdout)["position"], data["position"], atol=1e-6)


def test_cli_move_home_pose_torque_in_process(capsys):
    code = run(["move", str(OMX), "200", "0", "100", "--sim", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["reached"] and data["units"] == {"length": "mm", "angle": "deg"}
    assert run(["home", str(OMX), "--sim"]) == 0
    assert "reached" in capsys.readouterr().out
    assert run(["pose", str(OMX), "--sim", "--json"]) == 0
    pose = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(pose["position"], [274.0, 0.0, 205.0], atol=0.5)
    assert run(["torque", "on", str(OMX), "--sim"]) == 0
    assert "torque on" in capsys.readouterr().out
    assert run(["torque", "off", str(OMX), "--sim"]) == 0
    assert "a raised arm will fall" in capsys.readouterr().err


@pytest.mark.parametrize(("argv", "code", "needle"), [
    (["move", str(OMX), "2000", "0", "0", "--sim"], 1, "unreachable"),
    (["move", str(OMX), "200", "0", "100", "--sim", "--duration", "0.01"], 1, "needs at least"),
    (["move", str(OMX), "200", "0", "nan", "--sim"], 2, "finite"),
    (["move", str(OMX), "200", "0", "100", "--sim", "--port", "/dev/null"], 2, "not allowed with"),
    (["move", str(CONFIGS / "ur5.yaml"), "300", "0", "100", "--sim"], 2, "names no servos"),
    (["move", str(OMX), "200", "0", "100", "--port", "/nonexistent/tty"], 1, "cannot open"),
])
def test_move_errors_are_one_line(capsys, argv, code, needle):
    got = run(argv)
    err = capsys.readouterr().err
    assert got == code and needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_python_session_api_context_manager():
    session = connect(OMX, sim=True)
    with session:
        q = session.read_joints()
        np.testing.assert_allclose(q, 0.0, atol=1e-9)
        rep = session.move_joints(np.radians([10, -20, 30, 0]))
        assert rep.reached
    session.close()  # idempotent
    assert not session.bus.is_open
