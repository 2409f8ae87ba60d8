"""Arms served over Zenoh, on loopback: servers in subprocesses (``robokin serve``), driven from this process.

Every wait below is a bounded wait for an event (a liveliness token, a ``moving`` sample, a reply), never a timed
assertion. Arrival is checked from the servos: the simulated servos behind a pty live in this process.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import robokin
from drivers.control_table import Register
from robokin.remote import ArmGoneError, BusyError, NotServedError, RefusedError, connect
from robokin.remote.protocol import BadRequestError
from robokin.session.arm_session import MoveInterruptedError
from tests.conftest import CONFIGS, ROOT, wait_for
from tests.test_cli_bus import sim_bus_process

pytest.importorskip("zenoh")

OMX = str(CONFIGS / "openmanipulator_x.yaml")
DEADLINE_S = 30.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ep(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


@contextlib.contextmanager
def served(*args: str, cwd: Path = ROOT) -> Iterator[subprocess.Popen]:
    """``robokin serve ARGS`` in a subprocess, killed at the end."""
    log = open(os.devnull, "w")  # noqa: SIM115 - closed below
    proc = subprocess.Popen([sys.executable, "-m", "robokin", "serve", *args], cwd=cwd, stdout=log,
                            stderr=subprocess.PIPE, text=True)
    try:
        yield proc
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(proc.pid, signal.SIGCONT)
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        log.close()


def attach(key: str, port: int, proc: subprocess.Popen, **kw) -> robokin.remote.RemoteArm:
    """Connect once the server is up (bounded: fails with the server's stderr if it died)."""
    deadline = time.monotonic() + DEADLINE_S
    endpoint = kw.pop("endpoint", ep(port))
    while True:
        if proc.poll() is not None:
            raise AssertionError(f"server exited {proc.returncode}: {proc.stderr.read()}")
        try:
            return connect(key, connect=endpoint, timeout_s=1.0, **kw)
        except NotServedError:
            if time.monotonic() > deadline:
                raise


def in_thread(fn):
    box: dict = {}

    def run():
        try:
            box["value"] = fn()
        except BaseException as exc:
            box["error"] = exc

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th, box


def servos(link: Path) -> dict[str, list[int]]:
    """Present, goal and torque of the OMX's servos on a sim-bus link, read with the SDK (the arm's server gone)."""
    from drivers.bus import DynamixelBus

    ids = (11, 12, 13, 14)
    with DynamixelBus(str(link)) as bus:
        def settled() -> dict[str, list[int]] | None:  # the motion model has reached the last goal
            out = {name: [bus.read(i, reg) for i in ids] for name, reg in (
                ("present", Register.PRESENT_POSITION), ("goal", Register.GOAL_POSITION),
                ("torque", Register.TORQUE_ENABLE))}
            return out if all(abs(p - g) <= 1 for p, g in zip(out["present"], out["goal"])) else None
        return wait_for(settled, "the servos on their goals")


def tool_mm(ticks: list[int]) -> np.ndarray:
    q = np.array([(t - 2048) * 2 * np.pi / 4096 for t in ticks])
    return robokin.load_arm(OMX).fk(q)[:3, 3] * 1000


def test_two_served_arms_driven_from_one_client(tmp_path):
    pa, pb = free_port(), free_port()
    with served(OMX, "--sim", "--key", "robokin/a", "--listen", ep(pa)) as sa, \
            served(OMX, "--sim", "--key", "robokin/b", "--listen", ep(pb)) as sb:
        a, b = attach("robokin/a", pa, sa), attach("robokin/b", pb, sb)
        try:
            sample = a.wait_sample()
            assert set(sample) == {"t", "joints", "position", "moving", "torque"}
            assert len(sample["joints"]) == 4 and len(sample["position"]) == 3
            # both arms move at once; a second move on a moving arm is refused, not queued
            ta, ra = in_thread(lambda: a.move_to([0.2, 0.0, 0.1], duration_s=2.0))
            tb, rb = in_thread(lambda: b.move_joints(np.radians([30, -20, 30, 10])))
            wait_for(lambda: a.latest and a.latest["moving"], "arm a moving")
            with pytest.raises(BusyError, match="refused"):
                a.move_to([0.15, 0.0, 0.15])
            ta.join(DEADLINE_S)
            tb.join(DEADLINE_S)
            assert "error" not in ra and "error" not in rb, (ra, rb)
            assert ra["value"].reached and rb["value"].reached
            # arrival from a second, independent read of the servos (not from the move's reply)
            assert np.linalg.norm(a.arm.fk(a.read_joints())[:3, 3] - [0.2, 0.0, 0.1]) < 0.002
            assert np.allclose(np.degrees(b.read_joints()), [30, -20, 30, 10], atol=0.2)
            # bad requests: exit 2 refusals, typed; nothing moves
            with pytest.raises(BadRequestError, match="xyz"):
                a._query("move", {"xyz": [1, 2]})
            with pytest.raises(BadRequestError, match="unknown key"):
                a._query("move", {"xyz": [0.2, 0, 0.1], "fast": True})
            with pytest.raises(robokin.RobokinError, match="reach"):
                a.move_to([2.0, 0.0, 0.1])
            # stop interrupts a running move: it decelerates, holds, and the move raises as locally
            tb, rb = in_thread(lambda: b.move_joints(np.radians([-30, 10, 10, -10]), duration_s=3.0))
            wait_for(lambda: b.latest and b.latest["moving"], "arm b moving")
            assert b.stop()
            tb.join(DEADLINE_S)
            assert isinstance(rb.get("error"), MoveInterruptedError), rb
            assert rb["error"].joints is not None and abs(np.degrees(rb["error"].joints[0]) + 30) > 5
            from robokin.cli.remote import fleet

            rows = {r["key"]: r for r in fleet([ep(pa), ep(pb)], None)}
            assert set(rows) == {"robokin/a", "robokin/b"}
            assert rows["robokin/a"]["name"] == "openmanipulator_x" and rows["robokin/a"]["torque"] is True
        finally:
            a.close()
            b.close()


def test_cli_remote_verbs(tmp_path):
    port = free_port()
    with served(OMX, "--sim", "--listen", ep(port)) as proc:
        attach("robokin/openmanipulator_x", port, proc).close()
        r = subprocess.run([sys.executable, "-m", "robokin", "move", "150", "0", "150", "--remote",
                            "robokin/openmanipulator_x", "--connect", ep(port), "--json"], cwd=ROOT,
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        import json

        out = json.loads(r.stdout)
        assert out["reached"] and {"joints", "position", "error", "port", "units", "cycles"} <= set(out)
        r = subprocess.run([sys.executable, "-m", "robokin", "pose", str(CONFIGS / "ur5.yaml"), "--remote",
                            "robokin/openmanipulator_x", "--connect", ep(port)], cwd=ROOT, capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 2 and "serves 'openmanipulator_x', not 'ur5'" in r.stderr
        assert r.stderr.count("\n") == 1


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_serve_says_when_it_stops(sig):
    """Ctrl-C (or a service manager's SIGTERM) stops serve as it stops panel: exit 0, "robokin serve: stopped"."""
    port = free_port()
    with served(OMX, "--sim", "--listen", ep(port)) as proc:
        attach("robokin/openmanipulator_x", port, proc).close()
        proc.send_signal(sig)
        _out, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, err
        assert err.rstrip().splitlines()[-1] == "robokin serve: stopped", err
        assert "Traceback" not in err


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSTOP])
def test_server_killed_or_hung_mid_move_is_a_named_error(tmp_path, sig):
    """SIGKILL: the server's bus (a sim-bus pty) outlives it, and its arm holds; SIGSTOP: a hung server."""
    port = free_port()
    link = tmp_path / "omx"
    bus = sim_bus_process(str(link)) if sig == signal.SIGKILL else contextlib.nullcontext()
    where = ("--port", str(link)) if sig == signal.SIGKILL else ("--sim",)
    with bus, served(OMX, *where, "--listen", ep(port)) as proc:
        arm = attach("robokin/openmanipulator_x", port, proc)
        try:
            th, box = in_thread(lambda: arm.move_to([0.15, -0.15, 0.08], duration_s=4.0))
            wait_for(lambda: arm.latest and arm.latest["moving"] and
                     np.linalg.norm(np.array(arm.latest["position"]) - [274, 0, 205]) > 20, "the move well under way")
            os.kill(proc.pid, sig)
            th.join(DEADLINE_S)
            assert isinstance(box.get("error"), ArmGoneError), box
            assert "disappeared" in str(box["error"])
            with pytest.raises(ArmGoneError):
                arm.read_joints()
        finally:
            arm.close()
        if sig == signal.SIGKILL:  # the arm holds where the stream stopped: torque on, on its last goal, short
            # (reaped first: the client may see the server's sockets close before the dying process has closed
            # its port lock, and on a machine loaded to 8 a read in between was refused as "in use")
            proc.wait(timeout=DEADLINE_S)
            state = servos(link)
            assert state["torque"] == [1, 1, 1, 1]
            assert np.linalg.norm(tool_mm(state["present"]) - [150, -150, 80]) > 10
            assert np.linalg.norm(tool_mm(state["present"]) - [274, 0, 205]) > 10


def test_follower_follows_a_leader_moved_by_hand_and_holds_when_the_stream_stops():
    pl, pf = free_port(), free_port()
    with served(OMX, "--sim", "--key", "robokin/leader", "--listen", ep(pl)) as sl, \
            served(OMX, "--sim", "--key", "robokin/follower", "--listen", ep(pf), "--stale-ms", "200") as sf:
        leader, follower = attach("robokin/leader", pl, sl), attach("robokin/follower", pf, sf)
        proc = subprocess.Popen([sys.executable, "-m", "robokin", "follow", "robokin/leader", "robokin/follower",
                                 "--connect", ep(pl), "--connect", ep(pf), "--rate", "50"], cwd=ROOT,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            def hand(waist_deg: float) -> None:
                leader._query("sim/hand", {"joints": [waist_deg, 10, -10, 5]})

            def follower_deg() -> np.ndarray:
                return np.array(follower.latest["joints"]) if follower.latest else np.full(4, np.nan)

            wait_for(lambda: leader.latest and leader.latest["torque"] is False, "the leader, torque off")
            hand(30)
            wait_for(lambda: np.allclose(follower_deg(), [30, 10, -10, 5], atol=0.5), "the follower at the leader")
            assert follower.latest["torque"] is True
            # the hand keeps turning; the follow stream dies on the way: the follower decelerates and holds
            w = 30.0
            while follower_deg()[0] < 40 and w < 90:
                w += 1.0
                hand(w)
                time.sleep(0.03)
            proc.kill()
            proc.wait()
            for _ in range(10):
                w += 2.0
                hand(w)
            stats = wait_for(lambda: (lambda s: s if not s["active"] else None)(follower.stream_stats()),
                             "the follower's stream to end")
            assert stats["ended"] == "stale", stats
            assert stats["lag_median_ms"] is not None and stats["lag_median_ms"] > 0
            held = follower.read_joints()
            assert np.degrees(held[0]) < w - 10  # it did not follow the hand after the stream stopped
            # the samples say so too (the first one published after the end may still be on its way)
            latest = wait_for(lambda: follower.latest if follower.latest["moving"] is False else None,
                              "a sample of the follower at rest")
            assert latest["torque"] is True and np.allclose(latest["joints"], np.degrees(held), atol=0.5)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            leader.close()
            follower.close()


def _certs(d: Path) -> None:
    def sh(*cmd: str) -> None:
        subprocess.run(cmd, cwd=d, check=True, capture_output=True)

    ec = ("-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes")
    sh("openssl", "req", "-x509", *ec, "-keyout", "ca.key", "-out", "ca.pem", "-days", "30", "-subj", "/CN=robokin-ca")
    for name in ("server", "operator", "intruder"):
        sh("openssl", "req", *ec, "-keyout", f"{name}.key", "-out", f"{name}.csr", "-subj", f"/CN={name}")
        (d / f"{name}.ext").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
        sh("openssl", "x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
           "-out", f"{name}.pem", "-days", "30", "-extfile", f"{name}.ext")


def test_access_control_lets_an_operator_move_but_not_torque_and_refuses_strangers(tmp_path):
    """The README's worked example (examples/zenoh/): mTLS, default deny, CN=operator may move, not torque."""
    if subprocess.run(["openssl", "version"], capture_output=True).returncode != 0:
        pytest.skip("needs the openssl command to make test certificates")
    certs = tmp_path / "certs"
    certs.mkdir()
    _certs(certs)
    port = free_port()
    examples = ROOT / "examples" / "zenoh"
    server_cfg = (examples / "server_mtls_acl.json5").read_text().replace("7447", str(port))
    (tmp_path / "server.json5").write_text(server_cfg.replace("robokin/omx", "robokin/acl"))
    client_cfg = (examples / "client_mtls.json5").read_text().replace("7447", str(port))
    (tmp_path / "operator.json5").write_text(client_cfg)
    (tmp_path / "intruder.json5").write_text(client_cfg.replace("operator.", "intruder."))
    with served(OMX, "--sim", "--key", "robokin/acl", "--zenoh-config", "server.json5", cwd=tmp_path) as proc:
        cwd = os.getcwd()
        os.chdir(tmp_path)  # the configs name their certificates relative to here
        try:
            op = attach("robokin/acl", port, proc, endpoint=[], zenoh_config="operator.json5")
            try:
                rep = op.move_to([0.2, 0.0, 0.1])
                assert rep.reached
                with pytest.raises(RefusedError, match="access control"):
                    op.torque(False)
                assert op.pose()["joints"] == pytest.approx(np.degrees(rep.joints).tolist(), abs=1e-3)
            finally:
                op.close()
            with pytest.raises(NotServedError):
                connect("robokin/acl", zenoh_config="intruder.json5", timeout_s=1.0)
        finally:
            os.chdir(cwd)


PLAY_MOTION = """\
arm: openmanipulator_x
units: {length: mm, angle: deg}
keyframes:
  - {name: left, joints: [30, -20, 20, 0]}
  - {name: right, joints: [-30, -10, 30, 10], hold: 0.3}
  - {name: middle, joints: [0, 10, -10, 20]}
"""


def test_play_a_motion_file_on_a_served_arm(tmp_path):
    """The served ``play``: the file's text in, ``robokin play --json``'s output back; the keyframes checked from
    the server's published read-back (every keyframe here is a point of rest: the approach's end, a hold, the
    end), refusals typed with their exit code, one motion at a time, stop interrupts it."""
    from robokin.errors import ConfigError, exit_code

    port = free_port()
    path = tmp_path / "MOTION.yaml"
    path.write_text(PLAY_MOTION)
    key = np.array([[30, -20, 20, 0], [-30, -10, 30, 10], [0, 10, -10, 20]], dtype=float)
    with served(OMX, "--sim", "--listen", ep(port)) as proc:
        arm = attach("robokin/openmanipulator_x", port, proc)
        try:
            seen: list[list[float]] = []
            arm.on_sample(lambda msg: seen.append(msg["joints"]))
            r = subprocess.run([sys.executable, "-m", "robokin", "play", str(path), "--remote",
                                "robokin/openmanipulator_x", "--connect", ep(port), "--json"], cwd=ROOT,
                               capture_output=True, text=True, timeout=120)
            assert r.returncode == 0, r.stderr
            import json

            out = json.loads(r.stdout)
            assert set(out) == {"completed", "keyframes", "duration_s", "max_velocity_ratio",
                                "max_acceleration_ratio", "loops"}
            assert out["completed"] and out["loops"] == 1
            assert [k["name"] for k in out["keyframes"]] == ["left", "right", "middle"]
            assert all(k["reached"] for k in out["keyframes"]), out
            assert 0 < out["max_velocity_ratio"] <= 1 + 1e-6 and 0 < out["max_acceleration_ratio"] <= 1 + 1e-6
            # from the server's read-back of the servos, not from the reply: each keyframe passed, in order
            q = np.array(seen)
            hits = [int(np.argmin(np.max(np.abs(q - k), axis=1))) for k in key]
            assert [float(np.max(np.abs(q[i] - k))) for i, k in zip(hits, key)] == pytest.approx([0, 0, 0], abs=0.5)
            assert hits == sorted(hits)
            assert np.allclose(arm.pose()["joints"], key[-1], atol=0.2)  # a second, independent query
            # bad motion text: exit 2 refusals, one line naming the line and key; nothing moves
            for text, fragment in (("keyframes: [\n", "YAML syntax error"),
                                   (PLAY_MOTION.replace("[30, -20", "[30, -200"), "keyframes[0].joints[1]"),
                                   (PLAY_MOTION.replace("openmanipulator_x", "ur5"), "taught on 'ur5'")):
                with pytest.raises(ConfigError, match=re.escape(fragment)) as exc:
                    arm.play(text)
                assert exit_code(exc.value) == 2 and "\n" not in str(exc.value)
            with pytest.raises(BadRequestError, match="unknown key"):
                arm._query("play", {"motion": PLAY_MOTION, "fast": True})
            with pytest.raises(BadRequestError, match="motion"):
                arm._query("play", {"speed": 0.5})
            assert np.allclose(arm.pose()["joints"], key[-1], atol=0.2)
            # one motion at a time: a second play (or a move) while one plays is refused; stop interrupts it
            th, box = in_thread(lambda: arm.play(PLAY_MOTION, speed=0.5, loops=3))
            wait_for(lambda: arm.latest and arm.latest["moving"], "the play under way")
            with pytest.raises(BusyError, match="refused"):
                arm.play(PLAY_MOTION)
            with pytest.raises(BusyError, match="refused"):
                arm.move_joints(np.radians([0, 0, 0, 0]))
            assert arm.stop()
            th.join(DEADLINE_S)
            assert "error" not in box, box
            stopped = box["value"]
            assert stopped["completed"] is False and stopped["loops"] < 3
            assert not all(k["reached"] for k in stopped["keyframes"])  # the interrupted loop missed some
            wait_for(lambda: arm.latest and not arm.latest["moving"], "the arm holding")
            assert arm.move_joints(np.radians([0, 0, 0, 0])).reached  # the slot is free again
        finally:
            arm.close()
