"""Teleoperation on one machine: ``robokin follow LEADER_CONFIG --leader-port L FOLLOWER_CONFIG --port F`` in a
process of its own, both arms ``robokin sim-bus`` processes (the leader's with a hand socket, both with a trace).

Observed from outside: the follower's goal stream as its servos received it (the trace, on the simulator's clock),
the leader's trace (what was written to it), registers read with the unchanged SDK once the follow has let go of
the ports, the hand's own account of where the leader's shafts are. Every wait is a bounded wait for an event,
never a timed assertion.
"""

from __future__ import annotations

import contextlib
import json
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import robokin
from drivers.bus import DynamixelBus
from drivers.control_table import Register
from robokin.servos.mapping import joint_limits, joint_mappings
from robokin.simulated import Hand
from tests.conftest import CONFIGS, ROOT, wait_for
from tests.motion_checks import GOAL_POSITION_P2, TICK_RAD, rounding_allowance, trace_goal_stream, windowed
from tests.test_cli_bus import sim_bus_process
from tests.trace_helpers import load_trace

OMX = str(CONFIGS / "openmanipulator_x.yaml")
KOCH = str(CONFIGS / "koch_v1_1.yaml")
GUARD_S = 60.0
TORQUE_ENABLE_P2 = 64


class Follow:
    """``robokin follow`` in a subprocess; its stderr lines collected as they come."""

    def __init__(self, *argv: str) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "robokin", "follow", *argv], cwd=ROOT,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.err: list[str] = []
        self._reader = threading.Thread(target=lambda: self.err.extend(iter(self.proc.stderr.readline, "")),
                                        daemon=True)
        self._reader.start()

    def wait(self) -> tuple[int, str, str]:
        out = self.proc.stdout.read()
        rc = self.proc.wait(timeout=GUARD_S)
        self._reader.join(timeout=GUARD_S)
        return rc, out, "".join(self.err)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@contextlib.contextmanager
def two_arms(tmp_path: Path, leader_cfg: str = OMX, follower_cfg: str = OMX
             ) -> Iterator[tuple[str, Path, Hand, subprocess.Popen, str, Path, subprocess.Popen]]:
    """(leader link, leader trace, hand, leader sim-bus process, follower link, follower trace, its process)."""
    ll, lt, hs = str(tmp_path / "leader"), tmp_path / "leader.jsonl", str(tmp_path / "hand")
    fl, ft = str(tmp_path / "follower"), tmp_path / "follower.jsonl"
    with sim_bus_process(ll, "--trace", str(lt), "--hand", hs, config=leader_cfg) as lp, \
            sim_bus_process(fl, "--trace", str(ft), config=follower_cfg) as fp:
        yield ll, lt, Hand(hs), lp, fl, ft, fp


def start_follow(ll: str, fl: str, *extra: str, leader_cfg: str = OMX, follower_cfg: str = OMX) -> Follow:
    return Follow(leader_cfg, "--leader-port", ll, follower_cfg, "--port", fl, "--rate", "100", "--json", *extra)


STS_GOAL_POSITION = 42
"""Goal_Position of the STS3215 (Feetech's control table, as LeRobot's tables.py lists it); Dynamixel X: 116."""


def goals(trace: Path, cfg: str = OMX) -> tuple[np.ndarray, np.ndarray]:
    """The goal stream a follower of config ``cfg`` received (STS3215 servos: their own Goal_Position)."""
    mappings = joint_mappings(robokin.load_arm_spec(cfg))
    sts = mappings[0].model.name.startswith("STS")
    return trace_goal_stream(load_trace(trace), mappings, STS_GOAL_POSITION if sts else GOAL_POSITION_P2)


def assert_within_limits(trace: Path, cfg: str = OMX) -> tuple[np.ndarray, np.ndarray]:
    """The follower's goal stream, velocity and acceleration over 0.25 s windows inside the config's limits."""
    t, q = goals(trace, cfg)
    assert len(t) > 20, "the follower received no goal stream"
    spec = robokin.load_arm_spec(cfg)
    v_max, a_max = joint_limits(spec, joint_mappings(spec))
    v, a = windowed(t, q)
    dv, da = rounding_allowance()
    assert np.all(v <= v_max * 1.05 + dv), (v, v_max)
    assert np.all(a <= a_max * 1.1 + da), (a, a_max)
    return t, q


def leader_torque_writes(trace: Path) -> list[int]:
    """Every Torque Enable value written to the leader's servos, in order."""
    return [v for r in load_trace(trace) if r["inst"] in ("WRITE", "SYNC_WRITE") and r["address"] == TORQUE_ENABLE_P2
            for v in r["values"].values()]


def rad(q_cfg_deg) -> np.ndarray:
    return np.radians(np.asarray(q_cfg_deg, dtype=float))


def moving(trace: Path) -> bool:
    t, q = goals(trace)
    return len(q) > 5 and bool(np.any(np.abs(q[-1] - q[0]) > np.radians(2)))


def test_a_leader_swept_fast_by_hand_is_followed_inside_the_limits_and_caught_up(tmp_path):
    """The hand sweeps the leader through every joint's whole range in 1.5 s (far faster than the follower may
    move), then puts it at a pose at once: the follower's goals stay inside its limits, end at the leader's pose,
    and the leader's torque was turned off and never on (its trace, and its register read with the SDK)."""
    with two_arms(tmp_path) as (ll, lt, hand, _, fl, ft, _fp):
        assert subprocess.run([sys.executable, "-m", "robokin", "torque", "on", OMX, "--port", ll], cwd=ROOT,
                              capture_output=True, timeout=GUARD_S).returncode == 0  # it starts with torque on
        f = start_follow(ll, fl)
        try:
            wait_for(lambda: leader_torque_writes(lt)[-1:] == [0] * 1 and len(goals(ft)[0]) > 10,
                     "the follow to turn the leader's torque off and stream goals", GUARD_S)
            assert hand.sweep(1.5).held == ()  # torque off: the hand moves every joint
            final = [35.0, -20.0, 25.0, -30.0]
            assert hand.pose(final).held == ()  # a teleport
            wait_for(lambda: (lambda q: len(q) and np.allclose(q[-1], rad(final), atol=np.radians(0.3)))(goals(ft)[1]),
                     "the follower's goals at the leader's final pose", GUARD_S)
            f.proc.send_signal(signal.SIGINT)
            rc, out, err = f.wait()
        finally:
            f.kill()
        assert rc == 0 and "Traceback" not in err, err
        assert json.loads(out)["ended"] == "stopped"
        t, q = assert_within_limits(ft)
        span = q.max(axis=0) - q.min(axis=0)
        # it followed the sweep, not only the teleport: a joint went further than the final pose alone takes it.
        # Not every joint: how far each went depends on how often the leader was read during the 1.5 s sweep
        # (on a loaded machine the shoulder went 21 deg, 1 deg beyond its final pose, the waist 57)
        assert np.any(span > np.abs(rad(final) - q[0]) + np.radians(10)), np.degrees(span)
        writes = leader_torque_writes(lt)
        off_at = max(i for i, v in enumerate(writes) if v == 1) + 1  # after the test's own torque on
        assert writes[off_at:] and set(writes[off_at:]) == {0}
        ids = [m.servo_id for m in joint_mappings(robokin.load_arm_spec(OMX))]
        with DynamixelBus(ll) as bus:
            assert [bus.read(i, Register.TORQUE_ENABLE) for i in ids] == [0] * len(ids)
        with DynamixelBus(fl) as bus:
            assert [bus.read(i, Register.TORQUE_ENABLE) for i in ids] == [1] * len(ids)
            m = joint_mappings(robokin.load_arm_spec(OMX))
            present = np.array([mi.from_ticks(bus.read(mi.servo_id, Register.PRESENT_POSITION)) for mi in m])
        assert np.allclose(present, rad(final), atol=np.radians(0.5)), np.degrees(present)


def test_the_leader_going_limp_is_announced_on_stderr_once_before_its_torque_goes_off(tmp_path):
    """A leader left standing with torque on falls when the follow turns it off: one stderr line says so first
    (servo IDs, hold the arm), before the follow's first target ('following …' is printed just before the
    stream starts), exactly once; stdout stays the JSON report; the torque-off write is still in the trace."""
    with two_arms(tmp_path) as (ll, lt, _hand, _, fl, ft, _fp):
        assert subprocess.run([sys.executable, "-m", "robokin", "torque", "on", OMX, "--port", ll], cwd=ROOT,
                              capture_output=True, timeout=GUARD_S).returncode == 0
        f = start_follow(ll, fl)
        try:
            wait_for(lambda: len(goals(ft)[0]) > 10, "the follow to stream goals", GUARD_S)
            f.proc.send_signal(signal.SIGINT)
            rc, out, err = f.wait()
        finally:
            f.kill()
        assert rc == 0 and "Traceback" not in err, err
        assert json.loads(out)["ended"] == "stopped"  # nothing but the report on stdout
        lines = err.splitlines()
        warned = [i for i, ln in enumerate(lines) if "hold the leader arm" in ln]
        assert len(warned) == 1, err
        line = lines[warned[0]]
        assert line.startswith("robokin follow: ") and "torque off" in line and "servos 11-14" in line, line
        assert len([ln for ln in lines if "torque off" in ln]) == 1, err  # once, not again after the torque went
        started = [i for i, ln in enumerate(lines) if ln.startswith("following ")]
        assert started and warned[0] < started[0], err
        writes = leader_torque_writes(lt)  # the test's torque on, then the follow's torque off
        off_at = max(i for i, v in enumerate(writes) if v == 1) + 1
        assert writes[off_at:] and set(writes[off_at:]) == {0}, writes


def test_ctrl_c_mid_motion_decelerates_the_follower_inside_its_limits_and_leaves_the_leader_limp(tmp_path):
    with two_arms(tmp_path) as (ll, lt, hand, _, fl, ft, _fp):
        f = start_follow(ll, fl)
        sweeping = threading.Thread(target=hand.sweep, args=(3.0,), daemon=True)
        try:
            wait_for(lambda: len(goals(ft)[0]) > 10, "the follow to stream goals", GUARD_S)
            sweeping.start()
            wait_for(lambda: moving(ft), "the follower moving with the leader", GUARD_S)
            f.proc.send_signal(signal.SIGINT)
            rc, out, err = f.wait()
        finally:
            f.kill()
            sweeping.join(timeout=GUARD_S)
        assert rc == 0 and "Traceback" not in err, err
        t, q = assert_within_limits(ft)
        assert np.all(np.abs(q[-1] - q[-2]) <= 1.5 * TICK_RAD)  # at rest when the stream ended
        m = joint_mappings(robokin.load_arm_spec(OMX))
        with DynamixelBus(fl) as bus:  # the follower holds its last goal, torque on
            assert [bus.read(mi.servo_id, Register.TORQUE_ENABLE) for mi in m] == [1] * len(m)
            assert [bus.read(mi.servo_id, Register.GOAL_POSITION) for mi in m] == [mi.to_ticks(v)
                                                                                  for mi, v in zip(m, q[-1])]
        with DynamixelBus(ll) as bus:
            assert [bus.read(mi.servo_id, Register.TORQUE_ENABLE) for mi in m] == [0] * len(m)
        assert 1 not in leader_torque_writes(lt)


def test_a_silent_leader_bus_makes_the_follower_hold_without_a_jump_and_the_follow_give_up(tmp_path):
    """The leader's sim-bus process is stopped (SIGSTOP) while the hand moves it: the follow says so in one line,
    the follower decelerates inside its limits and rests; after a silence of SILENT_GIVE_UP_S the follow ends
    with exit 1 ("leader gone")."""
    with two_arms(tmp_path) as (ll, lt, hand, leader_proc, fl, ft, _fp):
        f = start_follow(ll, fl)
        posing = threading.Thread(target=hand.pose, args=([60.0, 0.0, 0.0, 0.0], 4.0), daemon=True)
        try:
            wait_for(lambda: len(goals(ft)[0]) > 10, "the follow to stream goals", GUARD_S)
            posing.start()
            wait_for(lambda: moving(ft), "the follower moving with the leader", GUARD_S)
            leader_proc.send_signal(signal.SIGSTOP)
            try:
                rc, out, err = f.wait()  # the follow gives up on its own while the leader's bus is silent
            finally:
                leader_proc.send_signal(signal.SIGCONT)
        finally:
            f.kill()
            posing.join(timeout=GUARD_S)
        assert rc == 1 and "Traceback" not in err, err
        assert json.loads(out)["ended"] == "leader gone"
        silent = [ln for ln in err.splitlines() if "bus is silent" in ln]
        assert len(silent) == 1 and "holds" in silent[0] and "giving up after" in silent[0], err
        t, q = assert_within_limits(ft)  # no jump: it decelerated inside its limits
        assert np.all(np.abs(q[-1] - q[-2]) <= 1.5 * TICK_RAD)  # and rests
        assert np.radians(2) < q[-1, 0] < np.radians(58)  # where the leader was going, short of the hand's goal


MAP = ("pairs:\n  - {leader: waist, follower: joint_1, scale: -1}\n"
       "  - {leader: shoulder, follower: joint_2, offset: 5}\n")


SO101 = str(CONFIGS / "so101.yaml")
SO101_LEADER = str(CONFIGS / "so101_leader.yaml")
SO_TO_KOCH = ("pairs:\n  - {leader: shoulder_pan, follower: joint_1}\n"
              "  - {leader: shoulder_lift, follower: joint_2, scale: -1}\n"
              "  - {leader: elbow_flex, follower: joint_3, offset: 10}\n")


@pytest.mark.parametrize(("leader_cfg", "follower_cfg", "joint_map", "hand_q", "want_deg"), [
    (KOCH, KOCH, None, [20.0, -15.0, 10.0, 5.0, -5.0], [20.0, -15.0, 10.0, 5.0, -5.0]),
    (OMX, KOCH, MAP, [20.0, -15.0, 0.0, 0.0], [-20.0, -10.0, 0.0, 0.0, 0.0]),
    (SO101_LEADER, SO101, None, [20.0, -15.0, 10.0, 5.0, -5.0], [20.0, -15.0, 10.0, 5.0, -5.0]),
    # across vendors: unmapped joints hold where they are (0 on a fresh simulator)
    (SO101_LEADER, KOCH, SO_TO_KOCH, [20.0, -15.0, 10.0, 0.0, 0.0], [20.0, 15.0, 20.0, 0.0, 0.0]),
], ids=["koch-to-koch", "omx-to-koch-with-a-map", "so101-to-so101", "so101-to-koch-across-vendors"])
def test_a_follower_goes_where_the_map_puts_the_leaders_joints(tmp_path, leader_cfg, follower_cfg, joint_map,
                                                               hand_q, want_deg):
    """Koch → Koch and SO-101 → SO-101 (Feetech on both sides) by default (joint i to joint i); OMX → Koch and
    SO-101 (Feetech) → Koch (Dynamixel) with a map (scale and offset): the follower's goals, read from its bus
    trace, go where the map puts the leader's joints, inside the follower's limits."""
    extra: tuple[str, ...] = ()
    if joint_map:
        (tmp_path / "map.yaml").write_text(joint_map)
        extra = ("--map", str(tmp_path / "map.yaml"))
    with two_arms(tmp_path, leader_cfg, follower_cfg) as (ll, _lt, hand, _, fl, ft, _fp):
        f = start_follow(ll, fl, *extra, leader_cfg=leader_cfg, follower_cfg=follower_cfg)
        try:
            wait_for(lambda: len(goals(ft, follower_cfg)[0]) > 10, "the follow to stream goals", GUARD_S)
            hand.pose(hand_q, 0.5)
            wait_for(lambda: (lambda q: len(q) and np.allclose(q[-1], rad(want_deg), atol=np.radians(0.3)))(
                goals(ft, follower_cfg)[1]), "the follower at the mapped pose", GUARD_S)
            f.proc.send_signal(signal.SIGINT)
            rc, out, err = f.wait()
        finally:
            f.kill()
        assert rc == 0 and "Traceback" not in err, err
        assert_within_limits(ft, follower_cfg)


def test_the_follower_bus_dying_ends_the_follow_in_one_line_and_exit_1(tmp_path):
    """The follower's sim-bus process is killed (its adapter unplugged): the follow ends by itself, exit 1, one
    line naming the failure, no traceback; the leader's torque is still off."""
    with two_arms(tmp_path) as (ll, lt, _hand, _, fl, ft, follower_proc):
        f = start_follow(ll, fl)
        try:
            wait_for(lambda: len(goals(ft)[0]) > 10, "the follow to stream goals", GUARD_S)
            follower_proc.kill()
            follower_proc.wait(timeout=GUARD_S)
            rc, out, err = f.wait()
        finally:
            f.kill()
        assert rc == 1 and "Traceback" not in err, err
        assert json.loads(out)["ended"] == "follower failed"
        assert len([ln for ln in err.splitlines() if "the follower failed" in ln]) == 1, err
        with DynamixelBus(ll) as bus:
            assert [bus.read(i, Register.TORQUE_ENABLE) for i in (11, 12, 13, 14)] == [0, 0, 0, 0]
        assert 1 not in leader_torque_writes(lt)


@pytest.mark.parametrize(("argv", "needle"), [
    ([OMX, OMX, "--sim"], "is a config: give --leader-port PATH (its bus) or --leader-sim"),
    ([OMX, "--leader-sim", "--leader-port", "/dev/null", OMX, "--sim"], "not allowed with argument"),
    ([OMX, "--leader-sim", OMX, "--sim", "--rate", "0"], "--rate and --stale-ms must be > 0"),
])
def test_bad_follow_lines_are_one_line_and_exit_2(argv, needle):
    r = subprocess.run([sys.executable, "-m", "robokin", "follow", *argv], cwd=ROOT, capture_output=True, text=True,
                       timeout=GUARD_S)
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_both_simulated_in_process_run_for_the_duration_and_report_json():
    r = subprocess.run([sys.executable, "-m", "robokin", "follow", OMX, "--leader-sim", OMX, "--sim",
                        "--duration", "1", "--json"], cwd=ROOT, capture_output=True, text=True, timeout=GUARD_S)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["ended"] == "duration" and out["sent"] > 0 and out["follower"]["ended"] == "stopped"

