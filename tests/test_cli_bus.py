"""`robokin scan`, `robokin servo` and `robokin sim-bus` (a real pseudo-terminal, the SDK's own PortHandler)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager

import dynamixel_sdk as sdk
import pytest

from robokin.cli import run
from tests.bus_helpers import PatientPacketHandler, make_servos, sim_url
from tests.conftest import CONFIGS, ROOT

OMX = str(CONFIGS / "openmanipulator_x.yaml")


def cli(capsys, *argv):
    code = run(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@contextmanager
def sim_bus_process(link: str | None, *extra: str, config: str = OMX):
    """``robokin sim-bus CONFIG --link LINK EXTRA…`` in a child process, yielded once its link (and any
    --hand socket and --trace file) exist."""
    argv = [sys.executable, "-m", "robokin", "sim-bus", config, *(["--link", link] if link else []), *extra]
    waits = [link] if link else []
    waits += [extra[i + 1] for i, a in enumerate(extra[:-1]) if a in ("--hand", "--trace")]
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(400):
            if all(os.path.lexists(w) for w in waits) and (waits or proc.poll() is not None):
                break
            if proc.poll() is not None:
                raise AssertionError(proc.stderr.read())
            time.sleep(0.05)
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=10)


def test_scan_json_contract(capsys):
    servos = make_servos("XL330-M288", (5,)) + make_servos("XM430-W350", (1,))
    with sim_url(servos) as (sim, url):
        code, out, err = cli(capsys, "scan", "--port", url, "--json")
    assert code == 0
    assert json.loads(out) == [
        {"id": 1, "model_number": 1020, "model": "XM430-W350", "firmware": 46, "baudrate": 1000000, "protocol": 2},
        {"id": 5, "model_number": 1200, "model": "XL330-M288", "firmware": 46, "baudrate": 1000000, "protocol": 2}]


def test_servo_get_set_list_reboot(capsys):
    servos = make_servos("XM430-W350", (11,))
    with sim_url(servos) as (sim, url):
        assert cli(capsys, "servo", url, "11", "set", "goal_position", "3000")[0] == 0
        assert servos[0].get(servos[0].model.reg("goal_position").register) == 3000
        code, out, _ = cli(capsys, "servo", url, "11", "get", "goal_position", "--json")
        data = json.loads(out)
        assert code == 0 and data["value"] == 3000 and data["unit"] == "rad"
        code, out, _ = cli(capsys, "servo", url, "11", "list", "--json")
        assert code == 0 and {r["register"] for r in json.loads(out)} >= {"present_position", "id"}
        assert cli(capsys, "servo", url, "11", "reboot")[0] == 0


@pytest.mark.parametrize(("argv", "code", "needle"), [
    (["servo", "{url}", "11", "get", "goal_positon"], 2, "did you mean goal_position"),
    (["servo", "{url}", "11", "set", "torque_enable", "7"], 2, "outside [0, 1]"),
    (["servo", "{url}", "11", "set", "operating_mode", "x"], 2, "whole number"),
    (["servo", "{url}", "11", "get"], 2, "needs a REGISTER"),
    (["servo", "{url}", "42", "get", "led"], 1, "servo 42: no status packet"),
    (["scan", "--port", "/nonexistent/tty"], 1, "cannot open /nonexistent/tty"),
])
def test_bus_cli_errors_are_one_line(capsys, argv, code, needle):
    servos = make_servos("XM430-W350", (11,))
    with sim_url(servos) as (sim, url):
        got, out, err = cli(capsys, *[a.format(url=url) for a in argv])
    assert got == code and needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def read4(ph: PatientPacketHandler, port: sdk.PortHandler, sid: int, address: int) -> int:
    """A 4-byte read by the SDK (``ph`` repeats it after a timeout, as the driver does; a wrong or missing
    answer still fails)."""
    value, result, error = ph.read4ByteTxRx(port, sid, address)
    assert result == sdk.COMM_SUCCESS, f"servo {sid}: no answer ({ph.getTxRxResult(result)})"
    assert error == 0
    return value


def test_sim_bus_over_a_pty_with_the_sdks_own_port_handler(tmp_path):
    link = str(tmp_path / "omx")
    with sim_bus_process(link):
        port = sdk.PortHandler(link)  # the SDK's own class, unchanged
        assert port.openPort() and port.setBaudRate(1_000_000)
        ph = PatientPacketHandler(2.0)  # the SDK's, its requests repeated after a timeout (a frozen VM)
        found, result = ph.broadcastPing(port)
        assert result == sdk.COMM_SUCCESS and sorted(found) == [11, 12, 13, 14]
        assert ph.write1ByteTxRx(port, 12, 64, 1) == (sdk.COMM_SUCCESS, 0)
        assert ph.write4ByteTxRx(port, 12, 116, 2500) == (sdk.COMM_SUCCESS, 0)
        port.closePort()
        # a new client later sees the same servo state: it moved to its goal meanwhile
        port = sdk.PortHandler(link)
        assert port.openPort() and port.setBaudRate(1_000_000)
        for _ in range(100):
            value = read4(ph, port, 12, 132)
            if value == 2500:
                break
            time.sleep(0.05)
        assert value == 2500
        assert read4(ph, port, 12, 64) & 0xFF == 1
        # many round trips in a row, each answered with the right value
        assert all(read4(ph, port, 11, 116) == 2048 for _ in range(200))
        port.closePort()


def test_sim_bus_stops_cleanly_on_sigint_and_sigterm(tmp_path):
    for sig in (signal.SIGINT, signal.SIGTERM):
        link = str(tmp_path / f"arm{int(sig)}")
        with sim_bus_process(link) as proc:
            proc.send_signal(sig)
            assert proc.wait(timeout=10) == 0
            assert not os.path.lexists(link)
            assert "Traceback" not in proc.stderr.read()


def test_sim_bus_faults_and_bad_arguments(tmp_path, capsys):
    link = str(tmp_path / "faulty")
    with sim_bus_process(link, "--faults", "silent=13"):
        code, out, err = cli(capsys, "scan", "--port", link, "--json")
        assert code == 0 and [h["id"] for h in json.loads(out)] == [11, 12, 14]
    with sim_bus_process(str(tmp_path / "hot"), "--faults", "overload=12@0.2"):
        time.sleep(0.5)
        code, out, err = cli(capsys, "servo", str(tmp_path / "hot"), "12", "get", "present_position")
        assert code == 1 and "hardware alert (overload)" in err and "reboot" in err
        assert cli(capsys, "servo", str(tmp_path / "hot"), "12", "reboot")[0] == 0
        assert cli(capsys, "servo", str(tmp_path / "hot"), "12", "get", "hardware_error_status")[0] == 0
    code, out, err = cli(capsys, "sim-bus", OMX, "--link", str(tmp_path / "x"), "--faults", "loud=1")
    assert code == 2 and "unknown fault 'loud'" in err
    regular = tmp_path / "file"
    regular.write_text("keep me")
    code, out, err = cli(capsys, "sim-bus", OMX, "--link", str(regular))
    assert code == 2 and "not a symlink" in err and regular.read_text() == "keep me"
