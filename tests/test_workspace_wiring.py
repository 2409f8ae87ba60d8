"""The workspace wired into every planned motion (issue 18 §3), observed from outside: the CLI's exit code and its
one line, and the simulator's trace — after a refusal no servo received a Goal Position or a Torque Enable."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from robokin.arm import Arm
from robokin.model.config import load_arm_spec
from robokin.servos.mapping import joint_limits, joint_mappings
from robokin.session.arm_session import connect
from robokin.workspace import WorkspaceError, check_path, check_pose
from tests.conftest import CONFIGS, ROOT, wait_for
from tests.motion_checks import TICK_RAD
from tests.test_cli_bus import sim_bus_process
from tests.trace_helpers import load_trace

GOAL_POSITION = 116
TORQUE_ENABLE = 64
WRITES = ("WRITE", "SYNC_WRITE", "BULK_WRITE", "REG_WRITE")
OMX = str(CONFIGS / "openmanipulator_x.yaml")

# Waist about z, then shoulder and elbow about horizontal axes: a two-link arm in a vertical plane, shoulder at
# the base origin, which stands on the floor z = 0.
ARM = """
name: vertical_two_link
units: {length: mm, angle: deg}
workspace:
  floor_z: 0
  keep_out:
{boxes}
joints:
  - {{name: waist, type: revolute, alpha: 90, limits: [-170, 170], max_velocity: 90, max_acceleration: 360,
     servo: {{id: 1, model: XM430-W350}}}}
  - {{name: shoulder, type: revolute, a: 150, limits: [-120, 120], max_velocity: 90, max_acceleration: 360,
     servo: {{id: 2, model: XM430-W350}}}}
  - {{name: elbow, type: revolute, a: 150, limits: [-150, 150], max_velocity: 90, max_acceleration: 360,
     servo: {{id: 3, model: XM430-W350}}}}
"""
SHELF = "    - {name: shelf, min: [100, -300, 50], max: [350, 300, 150]}"
"""Over the forearm of the stretched-out zero pose (which lies on the floor), under the reach of the raised arm."""


def write_arm(tmp_path, boxes: str = "    []") -> str:
    cfg = tmp_path / "vertical.yaml"
    cfg.write_text(ARM.replace("{boxes}", boxes).replace("{{", "{").replace("}}", "}").replace(
        "  keep_out:\n    []", "  keep_out: []"))
    return str(cfg)


def motion_writes(records: list[dict]) -> list[dict]:
    """Writes of Goal Position or Torque Enable (what would move the arm or change its torque)."""
    return [r for r in records if r["inst"] in WRITES and r.get("address") in (GOAL_POSITION, TORQUE_ENABLE)]


def refusal(r: subprocess.CompletedProcess) -> str:
    """The one error line of a refused CLI run (exit 1, no traceback); other lines (what connect set up on the
    servos) are not the refusal's."""
    assert r.returncode == 1, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    lines = [line for line in r.stderr.splitlines() if ": error: " in line]
    assert len(lines) == 1, r.stderr
    return lines[0]


def robokin(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "robokin", *argv], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)


def test_the_issue_reproduction_is_refused_and_nothing_moves(tmp_path):
    """``robokin move configs/openmanipulator_x.yaml 0 0 -100``: one line, exit 1, on a bus (a sim-bus process
    with its trace) that then has received no goal and no torque change."""
    r = robokin("move", OMX, "0", "0", "-100", "--sim")
    assert r.stderr.count("\n") == 1
    assert refusal(r) == ("robokin move: error: the tool point cannot go there: the target (0.0, 0.0, -100.0) mm "
                          "is below the floor (z = 0 mm)")
    link, trace = str(tmp_path / "omx"), str(tmp_path / "bus.jsonl")
    with sim_bus_process(link, "--trace", trace):
        r = robokin("move", OMX, "0", "0", "-100", "--port", link)
        assert r.returncode == 1, r.stderr
        records = load_trace(trace)
    assert records, "the move connected (its setup reads reached the bus)"
    assert motion_writes(records) == []


def test_check_prints_the_workspace(tmp_path):
    cfg = write_arm(tmp_path, SHELF)
    r = robokin("check", cfg)
    assert r.returncode == 0, r.stderr
    assert "workspace (base frame): floor (z = 0 mm); keep-out box 'shelf' (min [100, -300, 50], max [350, 300, " \
           "150] mm)" in " ".join(r.stdout.split())
    r = robokin("check", cfg, "--json")
    assert json.loads(r.stdout)["workspace"] == {
        "frame": "base", "floor_z": 0.0,
        "keep_out": [{"name": "shelf", "min": [100.0, -300.0, 50.0], "max": [350.0, 300.0, 150.0]}]}
    r = robokin("check", str(CONFIGS / "lecture_planar_3link.yaml"), "--json")
    assert json.loads(r.stdout)["workspace"] is None


def test_ik_prefers_the_elbow_above_the_floor(tmp_path):
    """From a seed nearer elbow-down, IK's nearest answer puts the elbow below the floor; the plan takes the
    elbow-up answer, and the servos end there (read back)."""
    cfg = write_arm(tmp_path)
    with connect(cfg, sim=True) as s:
        target = np.array([0.2, 0.0, 0.05])
        seed = np.radians([0.0, 5.0, 60.0])
        nearest = s.arm.ik(target, seed)
        assert nearest.success and check_pose(s.arm, nearest.q, s.arm.spec.workspace) is not None, \
            "the test needs IK's nearest answer to be the blocked elbow-down one"
        q_goal, traj = s.plan_to(target, seed, rate_hz=100.0)
        assert check_path(s.arm, traj.q, s.arm.spec.workspace) is None
        assert s.arm.frames(q_goal)[2, 2, 3] > 0.1  # the elbow (frame 2's origin) stands well above the floor
        rep = s.move_to(target)
        assert rep.reached
        assert s.arm.frames(s.read_joints())[2, 2, 3] > 0.1


def test_a_move_through_a_box_is_refused_before_anything_moves(tmp_path):
    """The target over the shelf is clear, but every joint path to it from the zero pose sweeps the forearm
    through the shelf: one line naming the link, the box, the point and where on the path; the trace has no goal
    and no torque write after the request."""
    cfg = write_arm(tmp_path, SHELF)
    with connect(cfg, sim=True) as s:
        n = len(s.sim.trace_records())
        with pytest.raises(WorkspaceError) as exc:
            s.move_to([0.2, 0.0, 0.2])
        msg = str(exc.value)
        assert msg.startswith("link 3 (elbow → flange) would enter keep-out box 'shelf' (min [100, -300, 50], "
                              "max [350, 300, 150] mm) at ("), msg
        assert " mm, at " in msg and "% of the move (t = " in msg
        assert motion_writes(s.sim.trace_records()[n:]) == []
        assert s.read_joints() == pytest.approx(np.zeros(3), abs=1e-3)


def test_home_through_a_box_is_refused(tmp_path):
    """Waist round, then the arm raised behind: clear. Home from there swings the forearm through the shelf."""
    cfg = write_arm(tmp_path, SHELF)
    with connect(cfg, sim=True) as s:
        assert s.move_joints(np.radians([160.0, 0.0, 0.0])).reached
        assert s.move_joints(np.radians([160.0, 70.0, 0.0])).reached
        n = len(s.sim.trace_records())
        with pytest.raises(WorkspaceError, match=r"keep-out box 'shelf'.*% of the move"):
            s.move_joints(s.arm.home_q())
        assert motion_writes(s.sim.trace_records()[n:]) == []


def test_linear_move_refused_where_the_joint_move_is_not(tmp_path):
    """The OMX with the issue's camera box: a joint move to (100, 0, 50) finds a clear path, the straight line
    there runs the wrist link through the box: exit 1, one line that says so, and nothing on the bus moved."""
    text = (CONFIGS / "openmanipulator_x.yaml").read_text()
    assert "workspace:\n  floor_z: 0" in text
    cfg = tmp_path / "omx_camera.yaml"
    cfg.write_text(text.replace("workspace:\n", "workspace:\n  keep_out: [{name: camera, min: [150, -40, 0], "
                                                 "max: [250, 40, 120]}]\n", 1))
    line = refusal(robokin("move", str(cfg), "100", "0", "50", "--linear", "--sim"))
    assert "the straight line: link 4 (wrist → flange) would enter keep-out box 'camera'" in line
    assert "% of the move" in line
    r = robokin("move", str(cfg), "100", "0", "50", "--sim", "--json")
    assert r.returncode == 0, r.stderr


def test_play_is_refused_before_the_approach(tmp_path):
    """A motion whose spline raises the forearm through the shelf is refused before the approach (a clear move
    from zero to its first keyframe) moves anything."""
    cfg = write_arm(tmp_path, SHELF)
    motion = tmp_path / "m.yaml"
    motion.write_text(textwrap.dedent("""\
        arm: vertical_two_link
        keyframes:
          - {name: low, joints: [0, 5, 0]}
          - {name: raised, joints: [0, 100, 0]}
        """))
    line = refusal(robokin("play", str(motion), cfg, "--sim"))
    assert "the motion: link 3 (elbow → flange) would enter keep-out box 'shelf'" in line
    assert "% of the move" in line


def goal_joints(session, records: list[dict]) -> np.ndarray:
    """The joint values (N, n) of every Goal Position write that reached all the servos, in order."""
    out = []
    for r in records:
        if r["inst"] in WRITES and r.get("address") == GOAL_POSITION and len(r["values"]) == len(session.ids):
            ticks = {int(k): v for k, v in r["values"].items()}
            out.append([m.from_ticks(ticks[m.servo_id]) for m in session.mappings])
    return np.array(out)


def test_a_target_stream_refuses_blocked_targets_and_holds_before_a_box(tmp_path):
    """A blocked target is refused when pushed (nothing written); a clear target whose way there crosses the
    shelf is followed up to the shelf and held there: no goal the servos received, nor the joint path between
    consecutive goals, takes a link into it."""
    from robokin.remote.stream import TargetStream

    cfg = write_arm(tmp_path, SHELF)
    with connect(cfg, sim=True) as s:
        stream = TargetStream(s, stale_s=5.0)
        n = len(s.sim.trace_records())
        assert not stream.push(np.radians([0.0, 20.0, 0.0]))            # the forearm's tip in the shelf
        assert "keep-out box 'shelf'" in stream.refusal
        assert motion_writes(s.sim.trace_records()[n:]) == []
        up = np.radians([0.0, 100.0, 0.0])                                # clear, but the shelf is on the way
        assert stream.push(up)
        wait_for(lambda: stream.held is not None or not stream.active, "the stream to reach the shelf")
        assert stream.active and "keep-out box 'shelf'" in stream.held
        for _ in range(20):                                               # it goes on holding
            stream.push(up)
            time.sleep(0.01)
        stream.stop()
        Q = goal_joints(s, s.sim.trace_records()[n:])
        assert len(Q) > 10 and Q[:, 1].max() > np.radians(3.0), "the stream moved towards the target"
        assert check_path(s.arm, Q, s.arm.spec.workspace) is None


def test_panel_jog_into_a_box_is_refused_where_it_was_asked_and_draws_the_workspace(tmp_path):
    from robokin.panel.scene import add_workspace
    from tests.test_panel import reporting_panel

    cfg = write_arm(tmp_path, SHELF)
    with connect(cfg, sim=True) as s, reporting_panel(s, 7) as (panel, reports):
        n = len(s.sim.trace_records())
        assert panel.jog(7, np.radians([0.0, 100.0, 0.0])) is None
        wait_for(lambda: reports, "the jog's outcome")
        tab, text, error = reports[-1]
        assert error and tab == "arm" and "keep-out box 'shelf'" in text, reports
        assert motion_writes(s.sim.trace_records()[n:]) == []
        handles = add_workspace(panel._server.scene, s.arm)
        box = next(h for h in handles if type(h).__name__ == "BoxHandle")
        np.testing.assert_allclose(box.position, [0.225, 0.0, 0.1], atol=1e-12)   # the config's box, in m
        np.testing.assert_allclose(box.dimensions, [0.25, 0.6, 0.1], atol=1e-12)


def test_plot_draws_the_workspace_and_keeps_the_cloud_flag(tmp_path):
    cfg = write_arm(tmp_path, SHELF)
    r = robokin("plot", cfg, "-o", str(tmp_path / "a.svg"), "--json")
    out = json.loads(r.stdout)
    assert out["floor_z"] == 0.0 and out["keep_out"] == ["shelf"] and out["workspace_samples"] == 0
    r = robokin("plot", cfg, "-o", str(tmp_path / "b.png"), "--workspace", "--samples", "200")
    assert r.returncode == 0 and "200 sampled tool positions" in r.stdout
    assert "drawn from the config's workspace: floor (z = 0 mm); keep-out box 'shelf'" in r.stdout


def test_ik_verb_prefers_the_clear_answer_and_lists_clear_ones_first(tmp_path):
    """``robokin ik`` from a seed nearer elbow-down answers elbow-up; --all lists the clear solutions first and
    marks the blocked ones; a target in the floor is one line, exit 1."""
    cfg = write_arm(tmp_path)
    r = robokin("ik", cfg, "200", "0", "50", "--seed", "0", "5", "60", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["blocked_by"] is None and out["joints"][1] > 30          # the shoulder raised: elbow up
    r = robokin("ik", cfg, "200", "0", "50", "--seed", "0", "5", "60", "--all", "--json")
    out = json.loads(r.stdout)
    flags = out["solutions_blocked"]
    assert False in flags and True in flags and flags == sorted(flags)  # clear ones first
    assert refusal(robokin("ik", cfg, "0", "0", "-100")) == (
        "robokin ik: error: the tool point cannot go there: the target (0.0, 0.0, -100.0) mm is below the floor "
        "(z = 0 mm)")


def test_served_arm_refuses_requests_and_targets_out_of_its_workspace(tmp_path):
    """``robokin serve`` on a sim-bus link (with its trace): a move under the floor, a joint move whose goal is
    under it, and a streamed target under it are refused; the bus received no goal and no torque write."""
    pytest.importorskip("zenoh")
    from robokin.errors import RobokinError
    from tests.test_remote import attach, ep, free_port, served

    link, trace = str(tmp_path / "omx"), str(tmp_path / "bus.jsonl")
    port = free_port()
    with sim_bus_process(link, "--trace", trace), served(OMX, "--port", link, "--listen", ep(port)) as proc:
        arm = attach("robokin/openmanipulator_x", port, proc)
        try:
            with pytest.raises(RobokinError, match=r"below the floor \(z = 0 mm\)"):
                arm.move_to([0.0, 0.0, -0.1])
            with pytest.raises(RobokinError, match=r"link 4 \(wrist → flange\) would reach z = .* below the floor"):
                arm.move_joints(np.radians([0.0, 90.0, 60.0, 0.0]))
            os.set_blocking(proc.stderr.fileno(), False)
            log: list[str] = []

            def refused() -> bool:
                arm.send_target(np.radians([0.0, 90.0, 60.0, 0.0]))
                log.append(proc.stderr.read() or "")
                return "target refused (1): link 4 (wrist → flange) would reach z = " in "".join(log)

            wait_for(refused, "the server to refuse the target")
            assert arm.stream_stats()["active"] is False
        finally:
            arm.close()
        records = load_trace(trace)
    assert records and motion_writes(records) == []


def mean_velocities(t: np.ndarray, q: np.ndarray, over_s: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """(indices i (M,), velocities (M, n)): the mean velocity of a goal stream (t_s (N,), q (N, n)) from each goal
    i over the next ``over_s`` seconds (to the first goal at least that much later), however the cycles fell."""
    j = np.searchsorted(t, t + over_s)
    i = np.flatnonzero(j < len(t))
    return i, (q[j[i]] - q[i]) / (t[j[i]] - t[i])[:, None]


def braked(t: np.ndarray, q: np.ndarray, q_rest: np.ndarray, a_max: np.ndarray) -> bool:
    """Whether a goal stream (t_s (N,), q (N, n)) that comes to rest at ``q_rest`` braked for it: from every goal,
    the way left to the rest is at least v²/(2·1.1·a_max), v its :func:`mean_velocities` (no more than the
    velocity at the goal while it slows down; 1.1: the neighbouring tests' tolerance, two ticks for the rounding).
    A stall of the host between goals does not hide a stop that came too soon."""
    i, v = mean_velocities(t, q)
    return bool(np.all((q_rest - q[i]) * np.sign(v) >= v * v / (2 * 1.1 * a_max) - 2 * TICK_RAD))


PILLAR = "    - {name: pillar, min: [-60, 120, 0], max: [60, 400, 300]}"
"""Beside the raised arm: the waist turning from 0° toward 150° with the shoulder at 30° runs the forearm into it
at about 63°, after some 50° at full speed (the waist's 90°/s)."""


def test_a_follower_driven_at_speed_toward_a_box_brakes_in_time_and_follows_again(tmp_path):
    """``robokin follow`` (leader and follower ``robokin sim-bus`` processes, the follower's with a trace): the
    hand puts the leader's waist at once beyond the pillar, so the follower's targets lead through it at full
    speed. Its goal stream, as the servos received it, stays inside the velocity and acceleration limits and
    braked in time (:func:`braked`: stopping in one cycle from 90°/s, as the stream did before it braked, is an
    acceleration near 650°/s² in the windows of the limits' check, which a stall of the host at the stop hides;
    its braking distance is short by some 9° however the cycles fell), no link enters the pillar (checked densely
    between goals), the follower came to rest short of it, the follow said so once, and when the leader went back
    the follower followed it."""
    from tests.test_follow_local import GUARD_S, assert_within_limits, goals, start_follow, two_arms

    cfg = write_arm(tmp_path, PILLAR)
    spec = load_arm_spec(cfg)
    arm = Arm(spec)
    raised, beyond = [0.0, 30.0, 0.0], [150.0, 30.0, 0.0]
    assert check_pose(arm, np.radians(beyond), spec.workspace) is None, "the target itself is clear"

    def at(q_deg) -> bool:
        q = goals(ft, cfg)[1]
        return len(q) > 0 and np.allclose(q[-1], np.radians(q_deg), atol=np.radians(0.3))

    def resting_short() -> bool:
        q = goals(ft, cfg)[1]
        return len(q) > 30 and q[-1, 0] > np.radians(30.0) and bool(np.all(q[-30:] == q[-1]))

    with two_arms(tmp_path, cfg, cfg) as (ll, _lt, hand, _lp, fl, ft, _fp):
        f = start_follow(ll, fl, leader_cfg=cfg, follower_cfg=cfg)
        try:
            wait_for(lambda: len(goals(ft, cfg)[0]) > 10, "the follow to stream goals", GUARD_S)
            hand.pose(raised)
            wait_for(lambda: at(raised), "the follower raised", GUARD_S)
            n_raised = len(goals(ft, cfg)[0])
            hand.pose(beyond)  # at once: the targets jump past the pillar
            wait_for(resting_short, "the follower at rest, short of the pillar", GUARD_S)
            n_rest = len(goals(ft, cfg)[0])
            q_rest = goals(ft, cfg)[1][n_rest - 1]
            hand.pose(raised)
            wait_for(lambda: at(raised), "the follower back with the leader", GUARD_S)
            f.proc.send_signal(signal.SIGINT)
            rc, out, err = f.wait()
        finally:
            f.kill()
    assert rc == 0 and "Traceback" not in err, err
    t, q = assert_within_limits(ft, cfg)                                  # (1) inside the limits
    _, v = mean_velocities(t[n_raised:n_rest], q[n_raised:n_rest], 0.1)
    assert v[:, 0].max() > 0.8 * np.radians(90.0), "the waist went at speed toward the pillar"
    _, a_max = joint_limits(spec, joint_mappings(spec))
    assert braked(t[n_raised:n_rest], q[n_raised:n_rest], q_rest, a_max), "it stopped sooner than it can brake"
    assert check_path(arm, q, spec.workspace) is None                     # (2) no link in the pillar
    assert check_pose(arm, q_rest, spec.workspace) is None                # (3) at rest before it
    assert q_rest[0] > np.radians(40.0), np.degrees(q_rest)
    held = [line for line in err.splitlines() if "braked and held" in line]
    assert len(held) == 1, err                                            # (4) said once
    assert held[0].startswith("robokin follow: the follower braked and held: link ")
    assert "keep-out box 'pillar'" in held[0], held[0]
