"""Nothing changes on the arm before the request is known to be valid (issue 18 §2), seen from the servos' side.

Every verb that writes to servos gets a bad request; the test checks the exit code, one line on stderr naming the
cause, and the simulated bus's trace: no instruction that changes a servo (WRITE, SYNC_WRITE, REG_WRITE, BULK_WRITE,
REBOOT, …) — only reads, or no bus at all where the request is judged before the port opens. The simulated servos
are factory-fresh (Return Delay Time 250), so the connect-time set-up writes would show too.

The in-process ``--sim`` bus each run opens is the real :class:`drivers.sim.SimBus`; :func:`opened_sims` only
keeps a handle on it (and, where a test needs it, sets a register on a simulated servo before the verb talks to
it, as a person would have left a real one).
"""

from __future__ import annotations

import json
import re
import textwrap
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml

import robokin.simulated.arm as sim_arm
from drivers.control_table import Register
from robokin.cli import run
from robokin.errors import RobokinError
from robokin.session.arm_session import connect
from tests.conftest import CONFIGS, wait_for
from tests.trace_helpers import READS, changes

OMX = str(CONFIGS / "openmanipulator_x.yaml")


class OpenedSims(list):
    """The simulated buses opened so far; ``hooks`` run on each as it opens, before the verb talks to it."""

    def __init__(self) -> None:
        super().__init__()
        self.hooks: list[Callable] = []


@pytest.fixture
def opened_sims(monkeypatch) -> OpenedSims:
    """Every in-process simulated bus opened from now on (empty: nothing was opened)."""
    sims = OpenedSims()
    real = sim_arm.open_sim

    def keep(*args, **kwargs):
        url, bus, close = real(*args, **kwargs)
        for hook in sims.hooks:
            hook(bus)
        sims.append(bus)
        return url, bus, close

    monkeypatch.setattr(sim_arm, "open_sim", keep)
    return sims


def refused(capsys, argv: list[str], code: int, cause: str) -> str:
    """Run the CLI in-process; assert the exit code and exactly one stderr line that names ``cause``."""
    assert run([str(a) for a in argv]) == code, argv
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert cause in lines[0], lines[0]
    return lines[0]


def nothing_opened(sims: list) -> None:
    assert sims == [], "the request was judged after the bus opened"


def only_reads(sims: list) -> None:
    assert sims, "no bus was opened"
    for sim in sims:
        recs = sim.trace_records()
        assert changes(recs) == [], changes(recs)
        assert all(r["inst"] in READS for r in recs)


def omx_with(tmp_path: Path, calibration: dict | None) -> Path:
    """The shipped OMX config with ``calibration`` as its calibration block (None: none)."""
    data = yaml.safe_load(Path(OMX).read_text())
    data.pop("calibration", None)
    if calibration is not None:
        data["calibration"] = calibration
    out = tmp_path / "omx.yaml"
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    return out


# ---------------------------------------------------------------------------------------------- move, home
def test_move_to_an_unreachable_target_is_refused_before_the_port_opens(capsys, opened_sims):
    line = refused(capsys, ["move", OMX, "900", "0", "0", "--sim"], 1, "unreachable")
    assert "900 mm" in line and "457.231 mm" in line  # the config's units
    nothing_opened(opened_sims)


def test_move_linear_to_an_unreachable_target_is_refused_before_the_port_opens(capsys, opened_sims):
    refused(capsys, ["move", OMX, "0", "0", "-600", "--linear", "--sim"], 1, "unreachable")
    nothing_opened(opened_sims)


def test_move_outside_the_limits_is_refused_before_the_port_opens(capsys, opened_sims):
    # inside the reach ball, but behind and below the base where no joint values inside the limits get to
    refused(capsys, ["move", OMX, "0", "0", "-300", "--sim"], 1, "no joint values put the tool at")
    nothing_opened(opened_sims)


def test_move_with_a_duration_the_limits_cannot_keep_reads_only(capsys, opened_sims):
    refused(capsys, ["move", OMX, "150", "100", "150", "--duration", "0.01", "--sim"], 1,
            "a 0.01 s move would exceed the joint velocity/acceleration limits")
    only_reads(opened_sims)


def test_move_linear_too_fast_for_the_limits_reads_only(capsys, opened_sims):
    refused(capsys, ["move", OMX, "200", "0", "200", "--linear", "--duration", "0.3", "--sim"], 1,
            "a 0.3 s straight line would exceed the joint limits")
    only_reads(opened_sims)


@pytest.mark.parametrize("target", [(200, 0, 200), (150, 100, 150), (100, 150, 100)])
@pytest.mark.parametrize("duration", ["0.001", "0.01", "0.05"])
def test_move_linear_with_a_tiny_duration_says_it_is_too_short_and_what_is_enough_reads_only(
        capsys, opened_sims, target, duration):
    """Too few waypoints for the line were taken for a change of configuration ('joint … would jump'): the line
    is continuous, the duration is what is wrong, and the refusal says which duration is enough."""
    line = refused(capsys, ["move", OMX, *target, "--linear", "--duration", duration, "--sim"], 1,
                   f"a {float(duration):g} s straight line would exceed the joint limits by ")
    assert "configuration" not in line and "jump" not in line, line
    enough = re.search(r"; allow about ([0-9.]+) s$", line)
    assert enough and 0.5 < float(enough.group(1)) < 3.0, line
    only_reads(opened_sims)


def test_move_linear_in_the_duration_the_refusal_names_arrives(capsys):
    line = refused(capsys, ["move", OMX, "200", "0", "200", "--linear", "--duration", "0.01", "--sim"], 1,
                   "allow about")
    enough_s = float(re.search(r"allow about ([0-9.]+) s", line).group(1))
    assert run(["move", OMX, "200", "0", "200", "--linear", "--duration", f"{enough_s:g}", "--sim", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["reached"]


def test_move_with_a_bad_rate_is_refused_before_the_port_opens(capsys, opened_sims):
    refused(capsys, ["move", OMX, "150", "0", "150", "--rate", "0", "--sim"], 2, "--rate")
    nothing_opened(opened_sims)


def test_home_faster_than_the_limits_reads_only(capsys, opened_sims, tmp_path):
    mounting = tmp_path / "m.yaml"  # the arm stands away from home, so home takes time
    mounting.write_text("joints: {waist: {zero_tick: 3048}}\n")
    refused(capsys, ["home", OMX, "--duration", "0.01", "--sim", "--sim-mounting", mounting], 1,
            "a 0.01 s move would exceed")
    only_reads(opened_sims)


# ---------------------------------------------------------------------------------------------- the servo check
def cut_shoulder_limit(sim) -> None:
    """Servo 12 (shoulder) with a Min Position Limit that cuts the joint's range: the connect check refuses."""
    servo = next(s for s in sim.servos if s.servo_id == 12)
    servo.set(Register.MIN_POSITION_LIMIT, 1800)


@pytest.mark.parametrize("verb", ["torque", "record", "pose", "calibrate"])
def test_a_servo_the_check_refuses_gets_no_set_up_write(capsys, opened_sims, tmp_path, verb):
    """The check refuses (a position limit cuts a joint's range); before, it had already set Return Delay Time
    0 on the servos it had passed."""
    opened_sims.hooks.append(cut_shoulder_limit)
    argv = {"torque": ["torque", "off", OMX, "--sim"],
            "record": ["record", OMX, "--sim", "-o", tmp_path / "m.yaml", "--duration", "1"],
            "pose": ["pose", OMX, "--sim"],
            "calibrate": ["calibrate", OMX, "--sim", "--step", "zero", "--calibration", tmp_path / "cal.yaml"]}
    refused(capsys, argv[verb], 1, "min_position_limit 1800 cuts the joint's range")
    only_reads(opened_sims)
    assert not (tmp_path / "m.yaml").exists() and not (tmp_path / "cal.yaml").exists()


def test_torque_on_refused_where_a_joint_is_outside_its_limits_reads_only(capsys, opened_sims, tmp_path):
    mounting = tmp_path / "m.yaml"  # shoulder's shaft at true 0 reads as +150 deg (its limits end at 90)
    mounting.write_text("joints: {shoulder: {zero_tick: 3755}}\n")
    refused(capsys, ["torque", "on", OMX, "--sim", "--sim-mounting", mounting], 1, "outside its limits")
    only_reads(opened_sims)


# ---------------------------------------------------------------------------------------------- calibrate
def test_calibrate_direction_without_a_direction_pose_leaves_torque_alone(capsys, opened_sims, tmp_path):
    """The reproduction: it said "torque off — support the arm", dropped torque, then refused the config."""
    cfg = omx_with(tmp_path, None)
    line = refused(capsys, ["calibrate", cfg, "--sim", "--step", "direction", "--calibration", tmp_path / "c.yaml"],
                   2, "declares no second (direction) pose")
    assert "torque off" not in line
    nothing_opened(opened_sims)


def test_calibrate_an_unknown_pose_is_refused_before_the_port_opens(capsys, opened_sims, tmp_path):
    refused(capsys, ["calibrate", omx_with(tmp_path, None), "--sim", "--step", "zero", "--pose", "nosuch",
                     "--calibration", tmp_path / "c.yaml"], 2, "no pose 'nosuch'")
    nothing_opened(opened_sims)


@pytest.mark.parametrize("how", [["--step", "direction"], ["--step", "range", "--duration", "1"],
                                 ["--write-servos"]])
def test_calibrate_a_step_that_needs_the_zero_step_first_is_refused_before_the_port_opens(capsys, opened_sims,
                                                                                         tmp_path, how):
    cfg = omx_with(tmp_path, {"poses": [{"name": "zero", "joints": [0, 0, 0, 0]},
                                        {"name": "bent", "joints": [30, 30, 30, 30]}]})
    refused(capsys, ["calibrate", cfg, "--sim", *how, "--calibration", tmp_path / "c.yaml"], 1, "no zero step yet")
    nothing_opened(opened_sims)


def test_calibrate_a_file_that_cannot_be_written_is_refused_before_the_port_opens(capsys, opened_sims, tmp_path):
    (tmp_path / "plain").write_text("not a folder\n")
    refused(capsys, ["calibrate", OMX, "--sim", "--step", "zero", "--calibration", tmp_path / "plain" / "c.yaml"],
            2, "is not a directory")
    nothing_opened(opened_sims)


def test_calibrate_check_of_a_missing_file_is_refused_before_the_port_opens(capsys, opened_sims, tmp_path):
    refused(capsys, ["calibrate", OMX, "--sim", "--check", "--calibration", tmp_path / "none.yaml"], 1,
            "no such calibration file")
    nothing_opened(opened_sims)


def test_calibrate_check_reads_only(capsys, opened_sims, tmp_path):
    cal = tmp_path / "c.yaml"
    assert run(["calibrate", OMX, "--sim", "--step", "zero", "--calibration", str(cal), "--json"]) == 0
    capsys.readouterr()
    opened_sims.clear()
    assert run(["calibrate", OMX, "--sim", "--check", "--calibration", str(cal), "--json"]) == 0
    only_reads(opened_sims)


def test_calibrate_direction_where_no_joint_moved_leaves_torque_alone(capsys, opened_sims, tmp_path):
    cfg = omx_with(tmp_path, {"poses": [{"name": "zero", "joints": [0, 0, 0, 0]},
                                        {"name": "bent", "joints": [30, 30, 30, 30]}]})
    cal = tmp_path / "c.yaml"
    assert run(["calibrate", str(cfg), "--sim", "--step", "zero", "--calibration", str(cal), "--json"]) == 0
    capsys.readouterr()
    opened_sims.clear()
    before = cal.read_text()
    line = refused(capsys, ["calibrate", cfg, "--sim", "--step", "direction", "--calibration", cal], 1, "moved")
    assert "torque off" not in line
    only_reads(opened_sims)
    assert cal.read_text() == before


# ---------------------------------------------------------------------------------------------- record, play
def test_record_into_a_missing_folder_is_refused_before_the_port_opens(capsys, opened_sims, tmp_path):
    refused(capsys, ["record", OMX, "--sim", "-o", tmp_path / "no" / "m.yaml", "--duration", "1"], 2,
            "does not exist")
    nothing_opened(opened_sims)


def motion_file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "m.yaml"
    path.write_text(textwrap.dedent(text))
    return path


@pytest.mark.parametrize("arm, second, code, cause", [
    ("another_arm", "", 2, "the motion was taught on 'another_arm'"),
    ("openmanipulator_x", "- {name: b, joints: [60, 0, 0, 0], t: 0.2}\n", 1, "acceleration limit"),
], ids=["for-another-arm", "faster-than-the-limits"])
def test_play_a_motion_it_cannot_play_is_refused_before_the_port_opens(capsys, opened_sims, tmp_path, arm, second,
                                                                       code, cause):
    path = motion_file(tmp_path, f"arm: {arm}\nunits: {{length: mm, angle: deg}}\nkeyframes:\n"
                                 f"- {{name: a, joints: [0, 0, 0, 0]}}\n{second}")
    refused(capsys, ["play", path, OMX, "--sim"], code, cause)
    nothing_opened(opened_sims)


@pytest.mark.parametrize("xyz, cause, before_opening", [
    ("[900, 0, 0]", "keyframe 'k' at [900, 0, 0] mm is beyond the arm's reach", True),
    ("[0, 0, -300]", "keyframe 'k': no joint values", False),  # inside the reach: IK from where the arm is
])
def test_play_a_keyframe_no_joint_values_reach_writes_nothing(capsys, opened_sims, tmp_path, xyz, cause,
                                                               before_opening):
    path = motion_file(tmp_path, f"arm: openmanipulator_x\nunits: {{length: mm}}\nkeyframes:\n"
                                 f"- {{name: k, xyz: {xyz}}}\n")
    refused(capsys, ["play", path, OMX, "--sim"], 1, cause)
    (nothing_opened if before_opening else only_reads)(opened_sims)


# ---------------------------------------------------------------------------------------------- servo
@pytest.mark.parametrize("argv, cause", [
    (["set", "no_such_register", "1"], "no_such_register"),
    (["set", "goal_position", "one"], "whole number"),
    (["set", "goal_position", "99999"], "goal_position 99999 is outside the servo's position limits [0, 4095]"),
    (["set", "model_number", "2"], "model_number is read-only"),
    (["set", "return_delay_time", "300"], "return_delay_time 300 is outside [0, 254]"),
    (["set", "operating_mode", "4"], "written only with torque off"),
])
def test_servo_set_a_bad_value_writes_nothing(capsys, argv, cause):
    from tests.bus_helpers import make_servos, sim_url

    servos = make_servos("XM430-W350", [1])
    servos[0].set(Register.TORQUE_ENABLE, 1)
    with sim_url(servos) as (sim, url):
        refused(capsys, ["servo", url, "1", *argv], 2, cause)
        assert changes(sim.trace_records()) == []


def test_servo_reboot_of_a_missing_id_writes_nothing(capsys):
    from tests.bus_helpers import make_servos, sim_url

    with sim_url(make_servos("XM430-W350", [1])) as (sim, url):
        refused(capsys, ["servo", url, "7", "reboot"], 1, "7")
        assert changes(sim.trace_records()) == []


# ---------------------------------------------------------------------------------------------- panel
def test_panel_targets_it_refuses_leave_the_servos_alone():
    from tests.test_panel import reporting_panel

    with connect(OMX, sim=True) as session, reporting_panel(session, 1) as (panel, reports):
        outcome = panel.move_to(1, np.array([0.9, 0.0, 0.0]), False)
        if outcome is None:  # refused by the move's own thread
            wait_for(lambda: reports, "the move's outcome")
            outcome = reports[-1][1]
        assert "unreachable" in outcome, outcome
        assert changes(session.sim.trace_records()) == []


# ---------------------------------------------------------------------------------------------- serve, follow
def test_serve_refuses_bad_remote_requests_and_the_servos_get_no_write(tmp_path):
    """A served arm on a sim-bus in another process: remote move, home and play requests that cannot be met
    are refused, and the servos' trace holds nothing but reads from the server's start to its end."""
    pytest.importorskip("zenoh")
    from tests.test_cli_bus import sim_bus_process
    from tests.test_remote import attach, ep, free_port, served
    from tests.trace_helpers import load_trace

    link, trace, port = str(tmp_path / "omx"), tmp_path / "trace.jsonl", free_port()
    other = "arm: another_arm\nunits: {length: mm, angle: deg}\nkeyframes:\n- {name: a, joints: [0, 0, 0, 0]}\n"
    with sim_bus_process(link, "--trace", str(trace)), \
            served(OMX, "--port", link, "--key", "robokin/valid", "--listen", ep(port)) as proc:
        arm = attach("robokin/valid", port, proc)
        try:
            for request, cause in ((lambda: arm.move_to([0.9, 0.0, 0.0]), "unreachable"),
                                   (lambda: arm.move_to([0.15, 0.1, 0.15], duration_s=0.01), "would exceed"),
                                   (lambda: arm.play(other), "another_arm")):
                assert cause in wait_for(lambda request=request: refusal(request), "a refusal other than busy")
        finally:
            arm.close()
    recs = load_trace(trace)
    assert recs and changes(recs) == [], changes(recs)[:3]


def refusal(request: Callable[[], object]) -> str | None:
    """The message ``request()`` is refused with; None while the server is busy with the previous refusal (it
    replies before it frees its motion slot)."""
    from robokin.remote import BusyError

    try:
        request()
    except BusyError:
        return None
    except RobokinError as exc:
        return str(exc)
    raise AssertionError("the request was not refused")


def test_follow_with_a_bad_map_is_refused_before_the_follower_port_opens(capsys, opened_sims, tmp_path):
    pytest.importorskip("zenoh")
    from tests.test_remote import attach, ep, free_port, served

    bad = tmp_path / "map.yaml"
    bad.write_text("pairs:\n  - {leader: waist, follower: no_such_joint}\n")
    port = free_port()
    with served(OMX, "--sim", "--key", "robokin/leader", "--listen", ep(port)) as proc:
        attach("robokin/leader", port, proc).close()  # the leader is up
        refused(capsys, ["follow", "robokin/leader", OMX, "--sim", "--map", bad, "--connect", ep(port),
                         "--duration", "1"], 2, "'no_such_joint' is not a joint of openmanipulator_x")
    nothing_opened(opened_sims)
