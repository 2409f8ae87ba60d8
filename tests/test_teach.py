"""Teach and replay end to end on the simulated bus: shafts turned by the simulated hand (torque off) while
`robokin record` runs in its own process on `robokin sim-bus`; the replay checked from what the servos received
(the bus trace, or an in-process bus's log, with the simulator's own timestamps) and from what they report."""

from __future__ import annotations

import contextlib
import json
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import numpy as np
import pytest
import yaml

import robokin
from drivers.control_table import Register
from robokin.cli import run
from robokin.motion.files import load_motion
from robokin.session.arm_session import connect
from robokin.session.teach import arm_limits, play_motion
from robokin.simulated.hand import Hand
from tests.conftest import CONFIGS, ROOT
from tests.test_cli_bus import sim_bus_process
from tests.trace_helpers import WRITES, load_trace

OMX = CONFIGS / "openmanipulator_x.yaml"
ARM = robokin.load_arm(OMX)
TICKS_PER_DEG = 4096 / 360
IDS = (11, 12, 13, 14)
GOAL_POSITION = 116


# ---------------------------------------------------------------------------------------------- helpers
@contextlib.contextmanager
def sim_bus(tmp_path):
    """``robokin sim-bus`` in its own process (served at raised priority, as a user runs it) with the hand socket
    and the bus trace: (link, hand, trace path)."""
    link, sock, trace = str(tmp_path / "omx"), str(tmp_path / "hand"), str(tmp_path / "bus.jsonl")
    with sim_bus_process(link, "--hand", sock, "--trace", trace):
        yield link, Hand(sock), trace


def by_hand(hand: Hand, q_deg) -> None:
    """Turn every shaft (torque off) to the joint values ``q_deg`` (the hand's own check: it is there)."""
    res = hand.pose(list(q_deg))
    assert res.held == () and np.allclose(res.q_cfg, q_deg, atol=0.1), res


def by_hand_in_process(sim, q_deg) -> None:
    """The same on an in-process simulated bus."""
    with sim.lock:
        for sid, deg in zip(IDS, q_deg):
            s = sim.servo(sid)
            s.move_by_hand(2048 + deg * TICKS_PER_DEG - s.motion.position)


class Lines:
    """A process's stderr, line by line, waited for with a hang guard (not a timing assertion)."""

    def __init__(self, stream) -> None:
        self.q: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._pump, args=(stream,), daemon=True).start()

    def _pump(self, stream) -> None:
        for line in stream:
            self.q.put(line)
        self.q.put("")

    def everything(self) -> str:
        """What was seen plus what is still queued (call once the process has ended)."""
        while not self.q.empty():
            self.seen.append(self.q.get())
        return "".join(self.seen)

    def wait_for(self, needle: str, guard_s: float = 90.0) -> str:
        deadline = time.monotonic() + guard_s
        while time.monotonic() < deadline:
            try:
                line = self.q.get(timeout=1.0)
            except queue.Empty:
                continue
            self.seen.append(line)
            if needle in line:
                return line
            if line == "":
                break
        raise AssertionError(f"never saw {needle!r}; stderr so far: {''.join(self.seen)}")


def record_process(link: str, out, *args: str) -> subprocess.Popen:
    """``robokin record`` started with SIGINT ignored, as a shell script's background job inherits it (Ctrl-C
    must still stop it)."""
    return subprocess.Popen([sys.executable, "-X", "faulthandler", "-m", "robokin", "record", str(OMX), "--port", link,
                             "-o", str(out), *args], cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))


def goal_stream(sim, since: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(bus times (N,), joint values (N, 4) rad) of every SYNC_WRITE of Goal Position an in-process simulated
    bus received."""
    ts, rows = [], []
    for ins in list(sim.log)[since:]:
        if ins.inst != 0x83 or ins.params[0] | ins.params[1] << 8 != GOAL_POSITION:
            continue
        body = ins.params[4:]
        goal = {body[k]: int.from_bytes(body[k + 1:k + 5], "little", signed=True) for k in range(0, len(body), 5)}
        ts.append(ins.t_s)
        rows.append([(goal[i] - 2048) * 2 * np.pi / 4096 for i in IDS])
    return np.array(ts), np.array(rows)


def traced_goals(trace: str, since_s: float = -1.0) -> tuple[np.ndarray, np.ndarray]:
    """The same from a sim-bus trace file: goal writes that reached every servo, after bus time ``since_s``."""
    recs = [r for r in load_trace(trace) if r["inst"] in WRITES and r["address"] == GOAL_POSITION
            and all(str(i) in r["values"] for i in IDS) and r["t"] > since_s]
    t = np.array([r["t"] for r in recs])
    q = np.array([[(r["values"][str(i)] - 2048) * 2 * np.pi / 4096 for i in IDS] for r in recs])
    return t, q


STALL_S = 0.02
"""A gap between two goals longer than this while the arm moves is the host stalling (a loaded machine): the
servos stood at the last goal meanwhile, which no plan can smooth (only the servos' own profile could).
Windows around such stalls are left out of the limit check and counted."""


def host_stalls(t: np.ndarray, q: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) bus times of the stalls in a goal stream: a long gap while the goal was changing."""
    out = []
    step = np.max(np.abs(np.diff(q, axis=0)), axis=1)
    for k in np.flatnonzero(np.diff(t) > STALL_S):
        moving = (k > 0 and step[k - 1] > 0) or (k + 1 < len(step) and step[k + 1] > 0)
        if moving:
            out.append((t[k], t[k + 1] + 0.1))  # the gap and the resumption after it
    return out


def windowed_rates(t: np.ndarray, q: np.ndarray, window_s: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Velocity and acceleration (N', n) from a local quadratic least-squares fit of q against the bus time over
    every window of ``window_s`` (no nominal dt: the servos' own clock); windows touching a host stall are
    skipped (their number is returned)."""
    v, a, skipped = [], [], 0
    stalls = host_stalls(t, q)
    for c in range(len(t)):
        lo, hi = t[c] - window_s / 2, t[c] + window_s / 2
        m = (t >= lo) & (t <= hi)
        if lo < t[0] or hi > t[-1] or m.sum() < 5:
            continue
        if any(s0 < hi and s1 > lo for s0, s1 in stalls):
            skipped += 1
            continue
        x = t[m] - t[c]
        A = np.stack([np.ones_like(x), x, x * x], axis=1)
        coef, *_ = np.linalg.lstsq(A, q[m], rcond=None)
        v.append(coef[1])
        a.append(2 * coef[2])
    return np.abs(np.array(v)), np.abs(np.array(a)), skipped


def assert_within_limits(t: np.ndarray, q: np.ndarray) -> tuple[int, float]:
    """Every window free of host stalls inside the velocity and acceleration limits; (how many windows were
    checked, the highest ratio to a limit seen)."""
    v_max, a_max = arm_limits(ARM)
    v, a, skipped = windowed_rates(t, q, 0.25)
    if not len(v):
        return 0, 0.0
    rv, ra = (v / v_max).max(), (a / a_max).max()
    assert rv <= 1.05 and ra <= 1.10, f"velocity {rv:.3f}, acceleration {ra:.3f} of the limits ({skipped} skipped)"
    return len(v), max(rv, ra)


MIN_WINDOWS = 20
"""Stall-free 0.25 s windows a replay's goal stream must offer before its limits count as checked. A machine
loaded enough to stall the stream every few tenths of a second leaves fewer: that replay is inconclusive
(each of its windows was still checked) and runs again, up to :data:`REPLAYS` times."""
REPLAYS = 3


def assert_conclusive(seen: tuple[int, float], replay: Callable[[], tuple[int, float]]) -> None:
    """``seen`` (checked windows, peak ratio: :func:`assert_within_limits` of the first replay); ``replay()``
    runs and checks another while the last was inconclusive, up to :data:`REPLAYS` in all."""
    replays = 1
    while seen[0] < MIN_WINDOWS and replays < REPLAYS:
        seen, replays = replay(), replays + 1
    checked, peak = seen
    assert checked >= MIN_WINDOWS, (f"{replays} replays, each stalled by the machine in all but fewer than "
                                    f"{MIN_WINDOWS} windows")
    # the check bites: the plan runs at its limits, and the windows that survive a loaded machine's stalls
    # still see a good part of that (the 0.25 s fit averages the peaks down)
    assert peak > 0.3, f"at most {peak:.3f} of a limit: the check would not have seen a violation"


# ---------------------------------------------------------------------------------------------- teach → edit → replay
TAUGHT_DEG = [(10.0, -20.0, 30.0, 15.0), (40.0, 0.0, -25.0, 5.0), (-20.0, 15.0, 10.0, -30.0)]
XYZ_Q_DEG = (15.0, -10.0, 20.0, 10.0)


def teach(tmp_path, hand, link):
    path = tmp_path / "pick.yaml"
    proc = record_process(link, path, "--keyframes")
    err = Lines(proc.stderr)
    try:
        assert "a raised arm falls" in err.wait_for("torque off")
        for deg, name in zip(TAUGHT_DEG, ("pick", "", "place")):
            by_hand(hand, deg)
            proc.stdin.write(name + "\n")
            proc.stdin.flush()
            err.wait_for(f"stored {name or 'k2'}:")
        proc.stdin.close()
        assert proc.wait(timeout=60) == 0, "".join(err.seen)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.stdout.read().startswith("openmanipulator_x: wrote 3 keyframe(s)")
    m = load_motion(path)
    assert [k.name for k in m.keyframes] == ["pick", "k2", "place"]
    np.testing.assert_allclose([k.joints for k in m.keyframes], TAUGHT_DEG, atol=0.1)  # what the hand set
    # add a tool-point keyframe by editing the file, as a user would
    xyz = np.round(ARM.fk(np.radians(XYZ_Q_DEG))[:3, 3] * 1000, 1)
    path.write_text(path.read_text() + f"- name: lift\n  xyz: [{xyz[0]}, {xyz[1]}, {xyz[2]}]\n  hold: 0.3\n")
    return path, xyz / 1000


def check_passage(q: np.ndarray, xyz_m: np.ndarray) -> None:
    for deg in TAUGHT_DEG:  # the goal stream passes every joint keyframe
        assert np.min(np.max(np.abs(np.degrees(q) - deg), axis=1)) <= 1.0
    assert np.min(np.linalg.norm(ARM.fk(q)[:, :3, 3] - xyz_m, axis=1)) <= 0.001  # and the tool point


def replay_in_process(path, out: dict) -> None:
    """The taught file on an in-process bus from yet another pose, twice in a row: the report and the goal
    stream in ``out`` (or what failed in ``out["error"]``; run in a thread beside the replay over the pty)."""
    try:
        with connect(OMX, sim=True) as session:
            by_hand_in_process(session.sim, (35.0, -25.0, 40.0, -10.0))
            out["report"] = play_motion(session, load_motion(path), loops=2)
            out["goals"] = goal_stream(session.sim)
    except BaseException as exc:  # reported by the test thread
        out["error"] = exc


def check_in_process_replay(out: dict, xyz_m: np.ndarray) -> tuple[int, float]:
    assert "error" not in out, out.get("error")
    rep = out["report"]
    assert rep.completed and rep.loops == 2 and all(k.reached for k in rep.keyframes)
    t, q = out["goals"]
    check_passage(q, xyz_m)
    return assert_within_limits(t, q)


def replay_over_the_pty(path, link: str, hand, trace, xyz_m: np.ndarray, again: bool = False) -> tuple[int, float]:
    """``robokin play`` of the taught file from another pose: its report, and the goal stream the servos
    received (where it starts, no jump, every keyframe passed, inside the limits). ``again``: after a replay,
    which left the torque on, so the hand needs it off first."""
    if again:
        assert subprocess.run([sys.executable, "-m", "robokin", "torque", "off", str(OMX), "--port", link],
                              cwd=ROOT, capture_output=True, timeout=60).returncode == 0
    by_hand(hand, (-30.0, 20.0, -20.0, 0.0))  # replay from another pose (torque off: after teaching, or again)
    since = load_trace(trace)[-1]["t"]
    r = subprocess.run([sys.executable, "-m", "robokin", "play", str(path), str(OMX), "--port", link, "--json"],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert set(data) == {"completed", "keyframes", "duration_s", "max_velocity_ratio", "max_acceleration_ratio",
                         "loops"}
    assert data["completed"] is True and data["loops"] == 1
    assert [k["name"] for k in data["keyframes"]] == ["pick", "k2", "place", "lift"]
    assert all(k["reached"] and k["error"] <= 2.0 for k in data["keyframes"])  # mm, from read-back
    assert 0 < data["max_velocity_ratio"] <= 1 and 0.99 < data["max_acceleration_ratio"] <= 1
    t, q = traced_goals(trace, since)
    np.testing.assert_allclose(np.degrees(q[0]), [-30, 20, -20, 0], atol=0.1)  # starts where it stood
    assert np.all(np.max(np.abs(np.diff(q, axis=0)), axis=0) < np.radians(3))  # no jump anywhere
    check_passage(q, xyz_m)
    return assert_within_limits(t, q)


def test_teach_by_hand_edit_and_replay_from_another_pose(tmp_path):
    beside: dict = {}
    with sim_bus(tmp_path) as (link, hand, trace):
        path, xyz_m = teach(tmp_path, hand, link)
        # the same file on an in-process bus (its own simulated servos), at the same time as the replay here
        twice = threading.Thread(target=replay_in_process, args=(path, beside))
        twice.start()
        try:
            seen = replay_over_the_pty(path, link, hand, trace, xyz_m)
        finally:
            twice.join(timeout=300)
        assert_conclusive(seen, lambda: replay_over_the_pty(path, link, hand, trace, xyz_m, again=True))
    # the in-process bus, twice in a row
    assert not twice.is_alive()

    def in_process_again() -> tuple[int, float]:
        again: dict = {}
        replay_in_process(path, again)
        return check_in_process_replay(again, xyz_m)

    assert_conclusive(check_in_process_replay(beside, xyz_m), in_process_again)


def test_play_refuses_before_anything_moves(tmp_path, capsys):
    path = tmp_path / "m.yaml"
    path.write_text("arm: openmanipulator_x\nunits: {length: mm, angle: deg}\nkeyframes:\n"
                    "- {name: a, joints: [0, 0, 0, 0]}\n- {name: b, joints: [60, 0, 0, 0], t: 0.2}\n")
    assert run(["play", str(path), str(OMX), "--sim"]) == 1
    err = capsys.readouterr().err
    assert "exceed joint 'waist''s acceleration limit by" in err and "fastest that keeps every limit is speed" in err
    assert len([line for line in err.splitlines() if "error" in line]) == 1  # (beside the connect-time setup note)
    path.write_text("arm: openmanipulator_x\nunits: {length: mm}\nkeyframes:\n- {name: far, xyz: [900, 0, 0]}\n")
    with connect(OMX, sim=True) as session:
        before = len(session.sim.log)
        with pytest.raises(robokin.RobokinError, match="keyframe 'far': no joint values"):
            play_motion(session, load_motion(path))
        assert [i for i in list(session.sim.log)[before:] if i.inst in (0x03, 0x83, 0x93)] == []  # no write at all


def test_stop_mid_play_decelerates_holds_and_reports(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text("arm: openmanipulator_x\nkeyframes:\n- {name: a, joints: [0, 0, 0, 0]}\n"
                    "- {name: b, joints: [60, -20, 30, 0]}\n- {name: c, joints: [-60, 0, 0, 0]}\n")
    with connect(OMX, sim=True) as session:
        def stop_at(fraction: float) -> None:
            if fraction > 0.4:
                session.stop()

        rep = play_motion(session, load_motion(path), progress=stop_at)
        assert not rep.completed and rep.loops == 0 and "holds" in rep.message
        assert rep.keyframes[0].reached and not rep.keyframes[2].reached
        assert all(session.sim.servo(i).get(Register.TORQUE_ENABLE) == 1 for i in IDS)
        t, q = goal_stream(session.sim)
        c = np.radians([-60, 0, 0, 0])
        assert np.max(np.abs(q[-1] - c)) > np.radians(20)  # stopped on the way to c …
        np.testing.assert_allclose(q[-1], rep.joints, atol=np.radians(0.2))  # … and holds where it reports


# ---------------------------------------------------------------------------------------------- capture
def test_capture_while_the_hand_sweeps_holds_the_rate(tmp_path):
    with sim_bus(tmp_path) as (link, hand, trace):
        path = tmp_path / "wave.yaml"
        proc = record_process(link, path, "--rate", "50", "--duration", "4")
        err = Lines(proc.stderr)
        try:
            err.wait_for("recording at 50 Hz")
            swept = hand.sweep(3.0)  # every joint through its range and back, while the recorder runs
            assert proc.wait(timeout=90) == 0, "".join(err.seen)
        finally:
            if proc.poll() is None:
                proc.kill()
        m = load_motion(path)
        t, q = m.samples_t, m.samples_joints
        rate = (len(t) - 1) / (t[-1] - t[0])
        assert rate >= 45, f"{rate:.1f} samples/s"
        assert m.rate_hz == 50 and t[-1] >= 4.0
        info = hand.info()["joints"]
        lower = np.array([j["lower"] for j in info])
        upper = np.array([j["upper"] for j in info])
        span = q.max(axis=0) - q.min(axis=0)
        assert np.all(span > 0.8 * (upper - lower))  # the sweep is in the capture, joint by joint
        np.testing.assert_allclose(q[-1], swept.q_cfg, atol=0.2)  # and ends where the hand left the arm


def test_ctrl_c_during_a_record_leaves_a_valid_file(tmp_path):
    with sim_bus(tmp_path) as (link, hand, trace):
        path = tmp_path / "wave.yaml"
        proc = record_process(link, path, "--rate", "50")
        err = Lines(proc.stderr)
        try:
            err.wait_for("recording at 50 Hz")
            start = load_trace(trace)[-1]["t"]
            reads = 0
            for _ in range(1200):  # until the recorder has read the servos a good few times (hang guard)
                reads = sum(1 for r in load_trace(trace) if r["t"] > start and "READ" in r["inst"])
                if reads > 60 or proc.poll() is not None:
                    break
                time.sleep(0.05)
            assert reads > 60
            proc.send_signal(signal.SIGINT)
            try:
                code = proc.wait(timeout=60)
            except subprocess.TimeoutExpired:  # (seen once under heavy load): where every thread of it is
                proc.send_signal(signal.SIGABRT)  # faulthandler prints each thread's stack on stderr
                proc.wait(timeout=30)
                time.sleep(0.5)
                raise AssertionError("record still ran 60 s after SIGINT:\n" + err.everything()) from None
            assert code == 0, "".join(err.seen)
        finally:
            if proc.poll() is None:
                proc.kill()
        time.sleep(0.2)  # let the reader thread take the last lines
        assert "Traceback" not in err.everything()
        m = load_motion(path)
        assert len(m.samples_t) > 20 and m.samples_joints.shape[1] == 4
        m.check_arm(ARM)
        assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".wave")] == []  # no temp file left


def test_record_keyframes_from_a_pipe_and_bad_arguments(tmp_path, capsys, monkeypatch):
    import io

    path = tmp_path / "k.yaml"
    monkeypatch.setattr(sys, "stdin", io.StringIO("home\n\nhome\n"))
    assert run(["record", str(OMX), "--sim", "--keyframes", "-o", str(path)]) == 0
    assert [k.name for k in load_motion(path).keyframes] == ["home", "k2", "home-2"]
    capsys.readouterr()
    assert run(["record", str(OMX), "--sim", "--keyframes", "--duration", "2", "-o", str(path)]) == 2
    assert run(["record", str(OMX), "--sim", "-o", str(tmp_path / "no" / "x.yaml")]) == 2
    assert run(["record", str(OMX), "--sim", "--rate", "0", "-o", str(path)]) == 2
    errs = capsys.readouterr().err.strip().splitlines()
    assert len(errs) == 3 and all("error" in e for e in errs)


# ---------------------------------------------------------------------------------------------- post-processing
def write_capture(path, q_deg: np.ndarray, t: np.ndarray) -> None:
    doc = {"arm": "openmanipulator_x", "units": {"length": "mm", "angle": "deg"}, "rate_hz": 50,
           "samples": {"t": t.round(4).tolist(), "joints": q_deg.round(4).tolist()}}
    path.write_text(yaml.safe_dump(doc, default_flow_style=None))


def test_smooth_removes_injected_jitter_and_keeps_keyframes_within_tolerance(tmp_path, capsys):
    from robokin.motion.playback import evaluate_pieces, timed_pieces
    from robokin.motion.postprocess import smooth_samples

    rng = np.random.default_rng(11)
    t = np.arange(0, 4, 0.02)
    clean = np.stack([30 * (1 - np.cos(1.5 * t)), -20 * np.sin(t), 15 * np.sin(0.7 * t), 5 * t], axis=1)
    jitter = rng.normal(0, 0.5, clean.shape)
    src = tmp_path / "raw.yaml"
    write_capture(src, clean + jitter, t)
    out = tmp_path / "smooth.yaml"
    assert run(["smooth", str(src), "-o", str(out), "--tolerance", "0.5", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(report["removed_rms"], 0.5, rtol=0.25)  # it measured the jitter it removed
    m = load_motion(out)
    kt = np.array([k.t for k in m.keyframes])
    kq = np.array([k.joints for k in m.keyframes])
    assert 4 <= len(kt) < len(t) / 5
    # the keyframes keep the filtered capture within the tolerance (between them: straight interpolation) …
    filtered = smooth_samples(t, clean + jitter)
    lin = np.stack([np.interp(t, kt, kq[:, j]) for j in range(4)], axis=1)
    assert np.max(np.abs(lin - filtered)) <= 0.5 + 1e-4
    # … and the filter took the jitter out: measured against the jitter-free motion, on the replayed spline
    replay = evaluate_pieces(timed_pieces(kq, kt, np.zeros(len(kt))), t, 0, 4)
    rms_after = np.sqrt(np.mean((replay - clean)[10:-10] ** 2))
    assert rms_after < 0.5 * np.sqrt(np.mean(jitter ** 2))
    # tool tolerance through the config's FK
    out2 = tmp_path / "tool.yaml"
    assert run(["smooth", str(src), "-o", str(out2), "--tool-tolerance", "1", "--config", str(OMX)]) == 0
    assert "within 1 mm of the tool path" in capsys.readouterr().out
    assert run(["smooth", str(src), "-o", str(out2), "--tool-tolerance", "1"]) == 2  # needs --config
    assert "needs --config" in capsys.readouterr().err


def test_blend_cli_timed_and_untimed(tmp_path, capsys):
    from robokin.motion.playback import evaluate_pieces, plan_motion, timed_pieces

    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    head = "arm: openmanipulator_x\nunits: {length: mm, angle: deg}\nkeyframes:\n"
    a.write_text(head + "- {name: s, joints: [0, 0, 0, 0], t: 0}\n- {name: m, joints: [20, -10, 10, 0], t: 1.5}\n"
                        "- {name: e, joints: [40, 0, 0, 0], t: 3}\n")
    b.write_text(head + "- {name: s, joints: [45, 5, 0, 0], t: 0}\n- {name: f, joints: [80, 0, 0, 0], t: 3}\n")
    out = tmp_path / "ab.yaml"
    assert run(["blend", str(a), str(b), "-o", str(out), "--overlap", "1"]) == 0
    m = load_motion(out)
    names = [k.name for k in m.keyframes]
    # keyframes outside the overlap keep their names (A's e and B's s fall inside it)
    assert [n for n in names if not n.startswith("blend")] == ["s", "m", "f"]
    kt = np.array([k.t for k in m.keyframes])
    kq = np.array([k.joints for k in m.keyframes])
    assert kt[-1] == pytest.approx(5.0, abs=0.02)  # 3 + 3 - 1
    curve = timed_pieces(kq, kt, np.zeros(len(kt)))
    tt = np.linspace(0, kt[-1], 5001)
    v = evaluate_pieces(curve, tt, 1, 4)
    assert np.max(np.abs(np.diff(v, axis=0))) < 1.0  # deg/s per millisecond step: continuous velocity
    seam = (tt > 2.0) & (tt < 3.0)
    assert np.min(np.abs(v[seam, 0])) > 1.0  # the waist keeps moving through the seam: no stop
    ARM.check_q(np.radians(evaluate_pieces(curve, tt, 0, 4)), within_limits=True)
    # the blend can be played inside the limits
    v_max, a_max = arm_limits(ARM)
    plan = plan_motion(ARM, names, np.radians(kq), v_max, a_max, t_s=list(kt), speed=0.8)
    assert plan.velocity_ratio <= 1 and plan.acceleration_ratio <= 1
    # untimed keyframes are joined (no stop), an overlap for them is refused
    u = tmp_path / "u.yaml"
    u.write_text(head + "- {name: s, joints: [0, 0, 0, 0]}\n- {name: e, joints: [10, 0, 0, 0], hold: 1}\n")
    assert run(["blend", str(u), str(u), "-o", str(out)]) == 0
    m = load_motion(out)
    assert [k.name for k in m.keyframes] == ["s", "e", "s-b", "e-b"] and m.keyframes[1].hold == 0
    assert run(["blend", str(u), str(u), "-o", str(out), "--overlap", "1"]) == 2


# ---------------------------------------------------------------------------------------------- pictures
def test_plot_motion_writes_png_and_svg_that_differ_when_joints_differ(tmp_path, capsys):
    head = "arm: openmanipulator_x\nunits: {length: mm, angle: deg}\nkeyframes:\n"
    one, two = tmp_path / "one.yaml", tmp_path / "two.yaml"
    one.write_text(head + "- {name: a, joints: [0, 0, 0, 0]}\n- {name: b, joints: [30, -20, 20, 0]}\n"
                          "- {name: c, xyz: [200, 0, 100]}\n")
    two.write_text(head + "- {name: a, joints: [0, 0, 0, 0]}\n- {name: b, joints: [-30, 20, -10, 0]}\n"
                          "- {name: c, xyz: [200, 0, 100]}\n")
    outs = {}
    for src, ext in ((one, "png"), (two, "png"), (one, "svg")):
        out = tmp_path / f"{src.stem}.{ext}"
        assert run(["plot-motion", str(src), str(OMX), "-o", str(out)]) == 0
        outs[src.stem, ext] = out.read_bytes()
    assert outs["one", "png"].startswith(b"\x89PNG") and len(outs["one", "png"]) > 20_000
    assert b"<svg" in outs["one", "svg"][:500] and len(outs["one", "svg"]) > 20_000
    assert outs["one", "png"] != outs["two", "png"]
    assert run(["plot-motion", str(one), str(OMX), "-o", str(tmp_path / "x.jpg")]) == 2
    assert "expected a file ending in .png or .svg" in capsys.readouterr().err
