"""``robokin serve``: one arm session served over Zenoh (see :mod:`robokin.remote.protocol` for the keys).

Every command runs through the same session pipeline as the CLI (IK, planning inside the limits, streaming,
verified arrival) and replies with what the CLI's ``--json`` prints. One command at a time moves the arm: a
second motion while one runs is refused, not queued. Queryable callbacks only parse and dispatch; motions run in
a thread of their own so that ``stop`` (and ``pose``) are answered while the arm moves.
"""

from __future__ import annotations

import contextlib
import math
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from drivers.control_table import Register
from drivers.errors import DriverError
from robokin.errors import RobokinError
from robokin.model.transforms import pose_from_xyz_rpy
from robokin.remote.protocol import BadRequestError, BusyError, dumps, error_payload, loads
from robokin.remote.stream import DEFAULT_STALE_S, TargetStream
from robokin.session.arm_session import DEFAULT_RATE_HZ, DEFAULT_TOLERANCE_M, ArmSession
from robokin.session.results import move_result, pose_result
from robokin.version import __version__

DEFAULT_PUBLISH_HZ = 50.0
MOVE_KEYS = {"xyz", "rpy", "linear", "speed", "duration", "rate", "tolerance"}
JOINT_MOVE_KEYS = {"joints", "duration", "rate", "tolerance"}
PLAY_KEYS = {"motion", "speed", "loop", "rate", "tolerance"}


def _numbers(value: Any, n: int | None, what: str) -> list[float]:
    if not isinstance(value, list) or (n is not None and len(value) != n) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        count = f"{n} " if n is not None else ""
        raise BadRequestError(f"{what}: expected a list of {count}finite numbers, got {value!r}")
    return [float(v) for v in value]


def _positive(req: dict[str, Any], name: str) -> float | None:
    v = req.get(name)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
        raise BadRequestError(f"{name} must be a number > 0, got {v!r}")
    return float(v)


def _only(req: dict[str, Any], allowed: set[str], what: str) -> None:
    extra = sorted(set(req) - allowed)
    if extra:
        raise BadRequestError(f"{what}: unknown key(s) {', '.join(extra)}; valid keys: {', '.join(sorted(allowed))}")


class ArmServer:
    """Serves ``session`` under ``key`` on the open Zenoh session ``z``. ``close()`` stops a running motion
    (decelerating, holding) and undeclares everything; it does not close ``z`` or the arm session."""

    def __init__(self, session: ArmSession, z: Any, key: str, *, stale_s: float = DEFAULT_STALE_S,
                 publish_hz: float = DEFAULT_PUBLISH_HZ, sim_hand: bool = False, log: Callable[[str], None] | None
                 = None) -> None:
        if not publish_hz >= 20:
            raise BadRequestError(f"the publish rate must be >= 20 Hz, got {publish_hz:g}")
        self.session, self.z, self.key = session, z, key
        self.publish_hz, self.stale_s, self.sim_hand = publish_hz, stale_s, sim_hand
        self.log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
        spec = session.arm.spec
        self.m_per, self.rad_per = spec.length_unit.to_si, spec.angle_unit.to_si
        self._slot = threading.Lock()
        """The one motion slot: a move, home, play, torque change or target stream holds it."""
        self._closing = threading.Event()
        self._running = threading.Event()
        """The latest queried motion (move, home, play): set while it runs in its thread (one event per motion)."""
        self._stop_lock = threading.Lock()
        self._torque_on = self._read_torque()
        self._torque_read_s = time.monotonic()
        self.stream = TargetStream(session, stale_s=stale_s, acquire=lambda: self._slot.acquire(blocking=False),
                                   release=self._stream_done,
                                   on_hold=lambda why: self.log(f"robokin serve: target stream braked and held: {why}"))
        self._decls: list[Any] = []
        self._bad_targets = 0
        self._threads: list[threading.Thread] = []

    # ------------------------------------------------------------------------------------------------ life
    def start(self) -> None:
        z, k = self.z, self.key
        import zenoh

        self._pub = z.declare_publisher(f"{k}/joints", congestion_control=zenoh.CongestionControl.DROP)
        handlers: dict[str, Callable[[Any], None]] = {
            "move": self._q_move, "home": self._q_home, "pose": self._q_pose, "torque": self._q_torque,
            "stop": self._q_stop, "play": self._q_play, "info": self._q_info, "stream": self._q_stream}
        if self.sim_hand:
            handlers["sim/hand"] = self._q_hand
        for name, fn in handlers.items():
            self._decls.append(z.declare_queryable(f"{k}/{name}", self._guard(name, fn)))
        self._decls.append(z.declare_subscriber(f"{k}/target", self._on_target))
        self._token = z.liveliness().declare_token(f"{k}/alive")
        th = threading.Thread(target=self._publish_loop, name="robokin-publish", daemon=True)
        th.start()
        self._threads.append(th)

    def close(self) -> None:
        self._closing.set()
        self.session.stop()
        self.stream.stop()
        for th in self._threads:
            th.join(timeout=5)
        with contextlib.suppress(Exception):
            self._token.undeclare()
        for d in self._decls:
            with contextlib.suppress(Exception):
                d.undeclare()
        with contextlib.suppress(Exception):
            self._pub.undeclare()

    # ------------------------------------------------------------------------------------------------ state
    def _read_torque(self) -> bool:
        s = self.session
        with s.lock:
            return all(s.bus.read(sid, Register.TORQUE_ENABLE) == 1 for sid in s.ids)

    @property
    def moving(self) -> bool:
        return self.session.moving or self.stream.active

    def _current_q(self) -> tuple[np.ndarray, float]:
        """(joints rad / m, wall-clock time of the read): a fresh read when the arm is idle, else the last
        read-back of the running motion (its thread holds the session lock)."""
        s = self.session
        if s.lock.acquire(blocking=False):
            try:
                q = s.read_joints()
                if time.monotonic() - self._torque_read_s > 1.0 and not self._slot.locked():
                    self._torque_on, self._torque_read_s = self._read_torque(), time.monotonic()
            finally:
                s.lock.release()
            return q, time.time()
        if s.last_joints is None:
            raise BusyError("the arm has not been read yet")
        return s.last_joints, time.time() - (time.monotonic() - s.last_read_s)

    def _cfg(self, q: np.ndarray) -> list[float]:
        return [round(float(v), 6) for v in self.session.arm.spec.to_config_units(q)]

    def sample(self, q: np.ndarray, t: float) -> dict[str, Any]:
        """The ``joints`` message for joints ``q`` read at wall-clock ``t``."""
        p = self.session.arm.fk(q)[:3, 3] / self.m_per
        return {"t": round(t, 6), "joints": self._cfg(q), "position": [round(float(v), 6) for v in p],
                "moving": self.moving, "torque": self._torque_on or self.moving}

    def _publish_loop(self) -> None:
        period = 1.0 / self.publish_hz
        last_read = -1.0
        failed = False
        while not self._closing.is_set():
            t0 = time.perf_counter()
            try:
                if self.moving:  # publish every read-back of the motion
                    if self.session.last_read_s != last_read and self.session.last_joints is not None:
                        last_read = self.session.last_read_s
                        q, t = self.session.last_joints, time.time() - (time.monotonic() - last_read)
                        self._pub.put(dumps(self.sample(q, t)))
                    time.sleep(0.005)
                    continue
                q, t = self._current_q()
                last_read = self.session.last_read_s
                self._pub.put(dumps(self.sample(q, t)))
                failed = False
            except (DriverError, RobokinError) as exc:
                if not failed:
                    self.log(f"robokin serve: cannot read the arm: {exc}")
                failed = True
            wait = period - (time.perf_counter() - t0)
            if wait > 0:
                self._closing.wait(wait)

    # ------------------------------------------------------------------------------------------------ queries
    def _guard(self, name: str, fn: Callable[[Any], None]) -> Callable[[Any], None]:
        def handle(query: Any) -> None:
            try:
                fn(query)
            except Exception as exc:  # every refusal is one line to the client
                self._reply_err(query, exc)
        return handle

    def _reply(self, query: Any, obj: dict[str, Any]) -> None:
        query.reply(query.key_expr, dumps(obj))

    def _reply_err(self, query: Any, exc: BaseException) -> None:
        joints = getattr(exc, "joints", None)
        with contextlib.suppress(Exception):
            query.reply_err(dumps(error_payload(exc, self._cfg(joints) if joints is not None else None)))

    def _request(self, query: Any, what: str) -> dict[str, Any]:
        return loads(query.payload.to_bytes() if query.payload is not None else None, what)

    def _claim(self, what: str) -> None:
        if not self._slot.acquire(blocking=False):
            doing = "a target stream follows its targets" if self.stream.active else "a move is running"
            raise BusyError(f"{what} refused: {doing}; one command moves the arm at a time (send stop first)")

    def _motion(self, query: Any, what: str, run: Callable[[], Any],
                result: Callable[[Any], dict[str, Any]] | None = None) -> None:
        """Claim the slot (or refuse), run ``run()`` in a thread, reply with ``result(its return)`` (default: a
        MoveReport as ``robokin move --json`` prints it)."""
        self._claim(what)
        running = threading.Event()
        running.set()
        self._running = running

        def work() -> None:
            payload: dict[str, Any] | None = None
            error: Exception | None = None
            try:
                rep = run()
                self._torque_on = True
                payload = result(rep) if result is not None else move_result(self.session, rep)
            except Exception as exc:
                error = exc
            finally:
                with self._stop_lock:  # a stop still pending for this motion cannot touch the next
                    running.clear()
                self._slot.release()  # before the reply: a client's next request must find the slot free
            try:
                if error is None:
                    self._reply(query, payload)
                else:
                    self._reply_err(query, error)
            finally:
                query.drop()

        threading.Thread(target=work, name=f"robokin-{what}", daemon=True).start()

    def _pace(self, req: dict[str, Any]) -> tuple[float, float | None, float]:
        rate = _positive(req, "rate") or DEFAULT_RATE_HZ
        tol = _positive(req, "tolerance")
        return rate, _positive(req, "duration"), tol * self.m_per if tol else DEFAULT_TOLERANCE_M

    def _q_move(self, query: Any) -> None:
        req = self._request(query, "move")
        s = self.session
        if "joints" in req:
            _only(req, JOINT_MOVE_KEYS, "move")
            q = s.arm.check_q(s.arm.spec.from_config_units(np.array(_numbers(req["joints"], s.arm.dof, "joints"))),
                              within_limits=True, what="joints")
            rate, dur, tol = self._pace(req)
            self._motion(query, "move", lambda: s.move_joints(q, rate_hz=rate, duration_s=dur, tolerance_m=tol))
            return
        _only(req, MOVE_KEYS, "move")
        if "xyz" not in req:
            raise BadRequestError('move: give {"xyz": [x, y, z]} (and "rpy", "linear", "speed") or {"joints": [...]}')
        p = np.array(_numbers(req["xyz"], 3, "xyz")) * self.m_per
        target = pose_from_xyz_rpy(p, np.array(_numbers(req["rpy"], 3, "rpy")) * self.rad_per) \
            if req.get("rpy") is not None else p
        linear = req.get("linear", False)
        if not isinstance(linear, bool):
            raise BadRequestError(f"linear must be true or false, got {linear!r}")
        speed = _positive(req, "speed")
        rate, dur, tol = self._pace(req)
        if speed and dur:
            raise BadRequestError("move: give speed or duration, not both")
        self._motion(query, "move", lambda: s.move_to(target, linear=linear, rate_hz=rate, duration_s=dur,
                                                      speed_m_s=speed * self.m_per if speed else None,
                                                      tolerance_m=tol))

    def _q_home(self, query: Any) -> None:
        req = self._request(query, "home")
        _only(req, {"duration", "rate", "tolerance"}, "home")
        rate, dur, tol = self._pace(req)
        s = self.session
        self._motion(query, "home", lambda: s.move_joints(s.arm.home_q(), rate_hz=rate, duration_s=dur,
                                                          tolerance_m=tol))

    def _q_pose(self, query: Any) -> None:
        q, _ = self._current_q()
        self._reply(query, pose_result(self.session, q))

    def _q_torque(self, query: Any) -> None:
        req = self._request(query, "torque")
        _only(req, {"on"}, "torque")
        on = req.get("on")
        if not isinstance(on, bool):
            raise BadRequestError(f'torque: give {{"on": true|false}}, got {req!r}')
        self._claim("torque")
        try:
            self.session.torque(on)
            self._torque_on, self._torque_read_s = on, time.monotonic()
        finally:
            self._slot.release()
        self._reply(query, {"torque": on, "ids": self.session.ids})

    def _q_stop(self, query: Any) -> None:
        running = self._running
        was = self.session.moving or running.is_set()
        self.session.stop()
        if running.is_set():  # it may be between two moves (planning; a play's approach and spline)
            threading.Thread(target=self._stop_until_idle, args=(running,), name="robokin-stop", daemon=True).start()
        was = self.stream.stop(wait=False) or was
        self._reply(query, {"stopped": was})

    def _stop_until_idle(self, running: threading.Event) -> None:
        """Stop every move the motion ``running`` starts until it ends (a stop asked between two moves is kept;
        the next motion, once this one has ended, is not touched)."""
        while not self._closing.is_set():
            with self._stop_lock:
                if not running.is_set():
                    return
                if self.session.moving:
                    self.session.stop()
            time.sleep(0.002)

    def _q_play(self, query: Any) -> None:
        """Play a motion file's text ``{"motion": "<MOTION.yaml>", "speed"?, "loop"?, "rate"?, "tolerance"?}``
        as ``robokin play`` does; replies with what ``robokin play --json`` prints."""
        from robokin.motion.files import parse_motion_text
        from robokin.session.teach import run_play

        req = self._request(query, "play")
        _only(req, PLAY_KEYS, "play")
        text = req.get("motion")
        if not isinstance(text, str) or not text.strip():
            raise BadRequestError('play: give {"motion": "<the MOTION.yaml file\'s text>"} (and "speed", "loop", '
                                  '"rate", "tolerance")')
        loops = req.get("loop", 1)
        if isinstance(loops, bool) or not isinstance(loops, int) or loops < 1:
            raise BadRequestError(f"loop must be a whole number >= 1, got {loops!r}")
        speed = _positive(req, "speed") or 1.0
        rate, _, tol = self._pace(req)
        s = self.session
        motion = parse_motion_text(text, "motion")
        motion.check_arm(s.arm)  # a motion for another arm, or outside the limits: refused before the slot
        self._motion(query, "play", lambda: run_play(s, motion, speed=speed, loops=loops, rate_hz=rate,
                                                     tolerance_m=tol), result=lambda res: res[0])

    def _q_info(self, query: Any) -> None:
        s = self.session
        spec = s.arm.spec
        text = None
        if spec.path:
            with contextlib.suppress(OSError), open(spec.path, encoding="utf-8") as f:
                text = f.read()
        self._reply(query, {
            "key": self.key, "name": spec.name, "config": text, "joint_names": list(s.arm.joint_names),
            "units": {"length": spec.length_unit.value, "angle": spec.angle_unit.value}, "ids": s.ids,
            "port": s.bus.port_name, "publish_hz": self.publish_hz, "stale_ms": round(self.stale_s * 1000),
            "v_max": s.v_max.tolist(), "a_max": s.a_max.tolist(), "version": __version__, "sim": s.sim is not None})

    def _q_stream(self, query: Any) -> None:
        self._reply(query, self.stream.stats().as_dict())

    def _q_hand(self, query: Any) -> None:
        """--sim only: turn the simulated shafts by hand to joint values (config units; torque must be off)."""
        s = self.session
        req = self._request(query, "sim/hand")
        _only(req, {"joints"}, "sim/hand")
        q = s.arm.spec.from_config_units(np.array(_numbers(req.get("joints"), s.arm.dof, "joints")))
        assert s.sim is not None
        with s.lock:
            for m, v in zip(s.mappings, q):
                servo = s.sim.servo(m.servo_id)
                if servo is not None:
                    servo.move_by_hand(servo.actual(m.to_ticks(v)) - servo.motion.position)
        self._reply(query, {"joints": self._cfg(q)})

    def _on_target(self, sample: Any) -> None:
        """A jog/follow target ``{"joints": [...config units], "t"?: s}``; bad or refused targets are logged."""
        s = self.session
        try:
            req = loads(sample.payload.to_bytes(), "target")
            q = s.arm.spec.from_config_units(np.array(_numbers(req.get("joints"), s.arm.dof, "target joints")))
            q = s.arm.check_q(q, within_limits=True, what="target joints")
            t = req.get("t")
            if not self.stream.push(q, float(t) if isinstance(t, int | float) else None) and \
                    self.stream.refused in (1, 100, 1000):
                self.log(f"robokin serve: target refused ({self.stream.refused}): {self.stream.refusal}")
        except RobokinError as exc:
            self._bad_targets += 1
            if self._bad_targets in (1, 100, 1000):
                self.log(f"robokin serve: bad target ({self._bad_targets}), ignored: {exc}")

    def _stream_done(self) -> None:
        self._torque_read_s = float("-inf")  # the stream turned torque on: read it again before the next sample
        self._slot.release()
