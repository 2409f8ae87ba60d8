"""The panel without a browser: motions (files, plans inside the limits, play on the simulator), who may move
the arm, the token rule, registers by name, the CLI's one-line errors."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np
import pytest

from drivers.control_table import Register
from robokin.cli import run
from robokin.motion.files import from_si, load_motion, save_motion
from robokin.motion.planning import PlanningError
from robokin.panel.motions import PlayError, play, preview, with_keyframe
from robokin.panel.registers import read_table, writable_names, write_register
from robokin.panel.scene import arm_geometry, axis_segments, link_segments
from robokin.session.arm_session import connect
from tests.conftest import CONFIGS
from tests.test_browser_panel import servo_joints, wait_for

if TYPE_CHECKING:
    from robokin.panel import Panel

OMX = CONFIGS / "openmanipulator_x.yaml"


@pytest.fixture(scope="module")
def session():
    with connect(OMX, sim=True) as s:
        yield s


@contextlib.contextmanager
def reporting_panel(session, controller_id: int) -> Iterator[tuple[Panel, list[tuple[str, str, bool]]]]:
    """A Panel on ``session`` (no page) controlled by page ``controller_id``, with every report it makes
    (tab, text, error) collected in the list; closed at the end."""
    from robokin.panel import Panel

    panel = Panel(session, http_port=0)
    reports: list[tuple[str, str, bool]] = []
    panel.on_report(lambda *r: reports.append(r))
    try:
        panel.controller_id = controller_id
        yield panel, reports
    finally:
        panel.close()


# ---------------------------------------------------------------------------------------------- scene
def test_scene_links_join_the_dh_frame_origins_and_axes_sit_on_the_joints(session):
    arm = session.arm
    q = np.radians([20.0, -30.0, 40.0, 10.0])
    F, axes, origins = arm_geometry(arm, q)
    np.testing.assert_allclose(F[-1], arm.fk(q), atol=1e-12)  # the last frame is the tool
    seg = link_segments(F)
    assert seg.shape == (arm.dof + 1, 2, 3)
    np.testing.assert_allclose(seg[1:, 0], seg[:-1, 1])  # a chain: each link starts where the last ended
    ax = axis_segments(axes, origins, 0.05)
    np.testing.assert_allclose(ax.mean(axis=1), origins, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(ax[:, 1] - ax[:, 0], axis=1), 0.1, atol=1e-12)
    J = arm.jacobian(q)  # the drawn axes are the Jacobian's rotation axes
    np.testing.assert_allclose(axes, J[3:].T, atol=1e-12)


# ---------------------------------------------------------------------------------------------- motions
MOTION = """\
arm: openmanipulator_x
units: {length: mm, angle: deg}
keyframes:
  - {name: left, joints: [30, -20, 20, 0]}
  - {name: over, xyz: [200, 0, 150]}
  - {name: right, joints: [-30, -20, 20, 0], hold: 0.2}
  - {name: rest, joints: [0, 0, 0, 0]}
"""


def test_recorded_keyframes_join_the_motion_in_its_own_units_and_save_as_motion_yaml(session, tmp_path):
    arm = session.arm
    q1, q2 = np.radians([10.0, -20.0, 30.0, 5.0]), np.radians([-15.0, 5.0, 10.0, -5.0])
    m = with_keyframe(with_keyframe(None, arm, q1), arm, q2, name="k1")
    assert m.units == {"length": "mm", "angle": "deg"} and [k.name for k in m.keyframes] == ["k1", "k1-2"]
    np.testing.assert_allclose(m.keyframes[1].joints, [-15, 5, 10, -5])  # the config's units (deg)
    path = tmp_path / "rad.yaml"  # a file in radians stays in radians
    path.write_text("arm: openmanipulator_x\nunits: {angle: rad}\nkeyframes:\n  - {name: k2, joints: [0, 0.1, 0, 0]}\n")
    m = with_keyframe(load_motion(path), arm, q1)
    assert m.units["angle"] == "rad" and [k.name for k in m.keyframes] == ["k2", "k2-2"]
    np.testing.assert_allclose(m.keyframes[1].joints, q1)
    save_motion(path, m)
    back = load_motion(path)
    assert "units: {length: m, angle: rad}" in path.read_text()
    np.testing.assert_allclose([k.q for k in back.keyframes_si(arm)], [[0, 0.1, 0, 0], q1], atol=1e-6)
    capture = from_si(arm, t_s=np.array([0.0, 0.1]), q=np.array([q1, q2]), rate_hz=10.0)
    with pytest.raises(PlayError, match="capture"):
        with_keyframe(capture, arm, q1)


def test_the_preview_is_the_play_plan_through_every_keyframe_inside_the_limits(session, tmp_path):
    arm = session.arm
    path = tmp_path / "MOTION.yaml"
    path.write_text(MOTION)
    q0 = np.zeros(arm.dof)
    plan, traj = preview(session, load_motion(path), q0)
    assert plan.names == ("left", "over", "right", "rest")
    np.testing.assert_allclose(traj.q[0], np.radians([30, -20, 20, 0]), atol=1e-12)  # from the first keyframe
    for k in (0, 2, 3):  # the joint keyframes are waypoints; the xyz one puts the tool on its point
        assert np.min(np.max(np.abs(traj.q - plan.key_q[k]), axis=1)) < 1e-12
    tool = arm.fk(traj.q)[:, :3, 3]
    assert np.min(np.linalg.norm(tool - [0.2, 0.0, 0.15], axis=1)) < 1e-4
    assert np.all(np.diff(traj.t_s) > 0)
    assert np.all(np.abs(traj.velocities()) <= session.v_max * 1.02)
    assert np.all(np.abs(traj.accelerations()) <= session.a_max * 1.1)
    assert np.all((traj.q >= arm.lower - 1e-12) & (traj.q <= arm.upper + 1e-12))
    fast = tmp_path / "fast.yaml"  # timed faster than the joints can go: the reason, nothing planned
    fast.write_text("arm: openmanipulator_x\nkeyframes:\n  - {name: a, joints: [-60, 0, 0, 0]}\n"
                    "  - {name: b, joints: [60, 0, 0, 0], t: 0.1}\n")
    with pytest.raises(PlanningError, match="fastest that keeps every limit is speed"):
        preview(session, load_motion(fast), q0)


def test_a_motion_played_from_the_panel_passes_its_keyframes_on_the_servos_and_stop_holds(session, tmp_path):
    import threading

    arm = session.arm
    path = tmp_path / "MOTION.yaml"
    path.write_text(MOTION)
    motion = load_motion(path)
    assert play(session, motion).startswith("played 4 keyframe(s), all passed")
    np.testing.assert_allclose(servo_joints(session), np.zeros(arm.dof), atol=np.radians(0.2))
    box: dict = {}

    def run() -> None:
        try:
            box["value"] = play(session, motion)
        except Exception as exc:
            box["error"] = exc

    th = threading.Thread(target=run, daemon=True)
    th.start()
    wait_for(lambda: session.moving, "the play under way")
    session.stop()
    th.join(30)
    assert isinstance(box.get("error"), PlayError) and str(box["error"]).startswith("stopped:"), box
    assert not session.moving  # it holds, torque on, without having gone on to the later keyframes
    assert [session.sim.servo(i).get(Register.TORQUE_ENABLE) for i in session.ids] == [1] * arm.dof
    assert np.max(np.abs(servo_joints(session) - np.radians([-30, -20, 20, 0]))) > np.radians(1)


# ---------------------------------------------------------------------------------------------- registers
def test_registers_offer_no_item_that_would_cut_the_link_and_writes_follow_the_rules(session):
    names = writable_names(session, 11)
    assert "led" in names and "goal_position" in names
    assert not {"id", "baud_rate", "present_position", "model_number"} & set(names)
    rows = {r.register: r for r in read_table(session, 11)}
    assert rows["model_number"].value == 1020 and rows["model_number"].access == "R"
    assert rows["present_position"].unit == "rad"
    assert "led := 1" in write_register(session, 11, "LED", 1)
    assert session.sim.servo(11).get(Register.LED) == 1
    with pytest.raises(Exception, match="read-only"):
        write_register(session, 11, "present_position", 5)


# ---------------------------------------------------------------------------------------------- pages and token
def test_only_the_controlling_page_may_move_and_loopback_needs_no_token(session):
    from robokin.panel import Panel, is_loopback

    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5")
    panel = Panel(session, http_port=0)
    try:
        assert panel.token is None and panel.check_token(None)
        assert panel.url == f"http://127.0.0.1:{panel.http_port}/"
        panel.controller_id = 7
        before = len(session.sim.log)
        assert "watching" in panel.jog(8, np.zeros(4))
        assert "watching" in panel.move_to(8, np.array([0.2, 0.0, 0.1]), False)
        with pytest.raises(RuntimeError, match="watching"):
            panel.torque(8, False)
        assert not panel.runner.busy
        assert [i for i in list(session.sim.log)[before:] if i.inst in (0x03, 0x83)] == []
        q_goal = np.radians([10.0, 0.0, 0.0, 0.0])
        assert panel.jog(7, q_goal) is None  # the controller may
        wait_for(lambda: not panel.runner.busy, "the jog to finish")
        np.testing.assert_allclose(servo_joints(session), q_goal, atol=np.radians(0.2))
    finally:
        panel.close()


def test_off_loopback_the_url_carries_a_random_token(session):
    from robokin.panel import Panel

    panel = Panel(session, host="127.0.0.1", http_port=0, token="s3cret")
    try:
        assert panel.url.endswith(f"/?websocket=ws://127.0.0.1:{panel.http_port}/?token=s3cret")
        assert panel.check_token("s3cret") and not panel.check_token("s3cre") and not panel.check_token(None)
        assert panel._server.request_share_url() is None  # no public share tunnel, whatever a page asks
    finally:
        panel.close()


# ---------------------------------------------------------------------------------------------- CLI
def test_panel_cli_bad_input_is_one_line_exit_2(capsys):
    assert run(["panel", str(OMX), "--sim", "--http-port", "70000"]) == 2
    assert "--http-port must be 0..65535" in capsys.readouterr().err
    assert run(["panel", str(OMX), "--sim", "--calibration", "no-such-cal.yaml"]) == 2  # handed to connect()
    err = capsys.readouterr().err.strip()
    assert "no-such-cal.yaml" in err and "calibration" in err and "\n" not in err
    assert run(["panel", str(OMX), "--sim", "--port", "/dev/ttyUSB0"]) == 2
    assert "not allowed with argument" in capsys.readouterr().err
    assert run(["panel", str(OMX), "--sim", "--host", "192.0.2.1", "--http-port", "0"]) == 2  # not ours
    err = capsys.readouterr().err.strip()
    assert "--host 192.0.2.1: cannot bind there" in err and "\n" not in err


def test_panel_verb_serves_the_page_until_sigterm():
    """`robokin panel --sim` prints the URL, serves viser's page there, and stops cleanly on SIGTERM."""
    import signal
    import subprocess
    import sys
    import urllib.request

    proc = subprocess.Popen([sys.executable, "-m", "robokin", "panel", str(OMX), "--sim", "--http-port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("robokin panel: openmanipulator_x on robokinsim://"), line
        url = line.split("open ", 1)[1].split()[0]
        assert url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url, timeout=30) as resp:
            assert resp.status == 200 and b"<div id=\"root\">" in resp.read()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 0
        assert "robokin panel: stopped" in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_hardware_errors_are_reported_where_they_happen_and_a_reboot_clears_them():
    from robokin.panel.registers import reboot

    with connect(OMX, sim=True) as session, reporting_panel(session, 1) as (panel, reports):
        before = len(session.sim.log)
        assert panel.jog(1, np.radians([60.0, 0.0, 0.0, 0.0])) is None
        wait_for(lambda: len([i for i in list(session.sim.log)[before:] if i.inst == 0x83]) > 5, "the jog stream")
        session.sim.servo(12).trip()  # overload mid-move
        wait_for(lambda: reports, "the jog's outcome")
        tab, text, error = reports[-1]
        assert tab == "arm" and error
        assert "servo 12 raised a hardware alert" in text and "reboot" in text and "\n" not in text
        assert session.sim.servo(12).get(Register.HARDWARE_ERROR_STATUS) != 0
        assert "rebooted" in reboot(session, 12)
        assert session.sim.servo(12).get(Register.HARDWARE_ERROR_STATUS) == 0
        session.sim.faults.silent = {13}  # a servo that stops answering shows in the live view
        panel.joints_now()
        assert "servo 13" in (panel.live_error or "")
        session.sim.faults.silent = set()
        panel.joints_now()
        assert panel.live_error is None


def test_stop_pressed_while_a_move_is_planned_still_stops_it():
    """Stop between Move and the first streamed goal (IK and planning) must not be lost."""

    with connect(OMX, sim=True) as session, reporting_panel(session, 1) as (panel, reports):
        with session.lock:  # hold the bus: the move cannot start streaming yet
            assert panel.move_to(1, np.array([0.15, 0.15, 0.1]), False, speed_m_s=0.05) is None
            wait_for(lambda: panel.runner.busy, "the move to be under way")
            assert not session.moving
            panel.stop()
        wait_for(lambda: reports, "the move's outcome")
        tab, text, error = reports[-1]
        assert tab == "target" and error and text.startswith("stopped: interrupted"), text
        p = session.arm.fk(servo_joints(session))[:3, 3]
        assert np.linalg.norm(p - [0.15, 0.15, 0.1]) > 0.05  # nowhere near the target


# ---------------------------------------------------------------------------------------------- skin
def test_panel_skin_follows_the_servo_joints_as_robokin_skin_deforms_them(session):
    """The live arm's skin layer, fed the joints read back from the servos, carries exactly the vertices of
    robokin.pictures.skin's own deformation (a separate binding of the same config) at those joints."""
    from robokin.panel import Panel
    from robokin.panel.scene import ArmView
    from robokin.panel.skin_view import SkinLayer
    from robokin.pictures.skin_mesh import skin_for_arm

    arm = session.arm
    reference = skin_for_arm(arm)  # what `robokin plot --skin` draws
    panel = Panel(session, http_port=0)
    try:
        scene = panel._server.scene
        view = ArmView(scene, arm, "skin_test")
        view.skin = SkinLayer(scene, panel.skin, "skin_test")
        q0 = session.read_joints()
        view.update(q0)
        assert view.skin.handle is None and not panel.skin.bound  # off by default: nothing bound or sent
        view.skin.set_enabled(True)
        assert view.skin.shown
        np.testing.assert_allclose(view.skin.vertices_m, reference.deform(q0), rtol=0, atol=1e-9)
        np.testing.assert_array_equal(view.skin.handle.faces, reference.faces)
        for q_goal in (np.radians([35.0, -40.0, 50.0, 30.0]), np.radians([-60.0, 20.0, -30.0, -45.0])):
            session.move_joints(q_goal, rate_hz=100.0)
            q = session.read_joints()  # over the bus, as the live loop reads them
            np.testing.assert_allclose(q, servo_joints(session), atol=1e-12)
            view.update(q)
            V_ref = reference.deform(servo_joints(session))
            np.testing.assert_allclose(view.skin.vertices_m, V_ref, rtol=0, atol=1e-9)
            np.testing.assert_allclose(view.skin.handle.vertices, V_ref, rtol=0, atol=1e-6)  # sent as float32
            assert np.abs(V_ref - reference.deform(q0)).max() > 0.05  # the skin really moved with the arm
        view.set_visible(False)  # hidden with its arm drawing: no work while hidden...
        V_hidden = view.skin.vertices_m
        view.update(q0)
        assert not view.skin.handle.visible and view.skin.vertices_m is V_hidden
        view.set_visible(True)  # ...and it catches up when shown again
        assert view.skin.handle.visible
        np.testing.assert_allclose(view.skin.vertices_m, reference.deform(q0), rtol=0, atol=1e-9)
    finally:
        panel.close()


def test_panel_skin_takes_the_config_skin_options_and_a_bad_mesh_leaves_it_off(tmp_path):
    import robokin
    from robokin.errors import RobokinError
    from robokin.panel.skin_view import PanelSkin, SkinLayer
    from robokin.pictures.skin import Skin, Tube

    cfg = tmp_path / "arm.yaml"
    cfg.write_text(OMX.read_text() + "skin: {radius: 20, bulge: 0.4}\n")  # mm, like the rest of the config
    arm = robokin.load_arm(cfg)
    skin = PanelSkin(arm).skin()
    assert skin.tube_radius_m == pytest.approx(0.020) and skin.bulge == 0.4
    q = np.radians([10.0, -50.0, 70.0, 20.0])
    np.testing.assert_allclose(PanelSkin(arm).vertices(q), Skin.tube(arm, Tube(0.020), bulge=0.4).deform(q),
                               rtol=0, atol=1e-9)
    (tmp_path / "bad.stl").write_bytes(b"solid x\n garbage\n")
    cfg.write_text(OMX.read_text() + "skin: {mesh: bad.stl}\n")
    layer = SkinLayer(None, PanelSkin(robokin.load_arm(cfg)), "arm")  # never reaches the scene
    with pytest.raises(RobokinError, match=r"bad\.stl.*skin\.mesh|skin\.mesh.*bad\.stl"):
        layer.set_enabled(True)
    layer.update(q)
    assert layer.handle is None and not layer.shown
