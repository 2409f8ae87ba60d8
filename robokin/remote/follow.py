"""Leader–follower teleoperation: a leader arm's joints (torque off, moved by hand) streamed to a follower.

Each leader sample is mapped joint by joint in SI (a map file: joint pairs, scale, offset), clipped into the
follower's limits, and sent as a target; the follower follows its targets through the filter of
:mod:`robokin.remote.stream` (:class:`~robokin.motion.tracking.TrackingFilter`: velocity feed-forward inside the
velocity, acceleration and per-cycle step limits) and holds when they go stale. The leader is served over Zenoh
(:class:`~robokin.remote.client.RemoteArm`) or on this machine (:class:`~robokin.remote.leader.LocalLeader`).

A map file (YAML; joints by name or index; ``offset`` in the follower joint's config unit)::

    pairs:
      - {leader: waist, follower: waist}
      - {leader: shoulder, follower: shoulder, scale: -1, offset: 10}
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import yaml

from robokin.arm import Arm
from robokin.errors import ConfigError


@dataclass(frozen=True)
class JointPair:
    """follower[follower] = scale · leader[leader] + offset_si (indices into each arm's joints)."""

    leader: int
    follower: int
    scale: float = 1.0
    offset_si: float = 0.0


@dataclass(frozen=True)
class JointMap:
    pairs: tuple[JointPair, ...]

    def __post_init__(self) -> None:
        followers = [p.follower for p in self.pairs]
        if len(set(followers)) != len(followers):
            raise ConfigError("a follower joint is mapped twice")

    def apply(self, q_leader: np.ndarray, q_hold: np.ndarray, follower: Arm) -> np.ndarray:
        """Follower joints (SI) for leader joints (SI); unmapped follower joints stay at ``q_hold``."""
        q = np.array(q_hold, dtype=float)
        for p in self.pairs:
            q[p.follower] = p.scale * q_leader[p.leader] + p.offset_si
        return np.clip(q, follower.lower, follower.upper)


def _joint_index(arm: Arm, value: Any, where: str, path: str) -> int:
    names = list(arm.joint_names)
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < arm.dof:
        return value
    if isinstance(value, str) and value in names:
        return names.index(value)
    raise ConfigError(f"{value!r} is not a joint of {arm.name}; choose from {', '.join(names)} or 0..{arm.dof - 1}",
                      path=path, key=where)


def default_map(leader: Arm, follower: Arm) -> JointMap:
    """Joint i to joint i for the joints both arms have, where their types match."""
    pairs = []
    for i in range(min(leader.dof, follower.dof)):
        if leader.spec.joints[i].type != follower.spec.joints[i].type:
            raise ConfigError(f"joint {i} is {leader.spec.joints[i].type.value} on {leader.name} but "
                              f"{follower.spec.joints[i].type.value} on {follower.name}: give --map FILE")
        pairs.append(JointPair(i, i))
    return JointMap(tuple(pairs))


def load_map(path: str | Path, leader: Arm, follower: Arm) -> JointMap:
    p = str(path)
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError("no such file", path=p) from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"not YAML: {' '.join(str(exc).split())}", path=p) from None
    if not isinstance(data, dict) or not isinstance(data.get("pairs"), list) or not data["pairs"]:
        raise ConfigError("expected 'pairs:' with a list of {leader, follower, scale?, offset?}", path=p)
    pairs = []
    for k, item in enumerate(data["pairs"]):
        where = f"pairs[{k}]"
        if not isinstance(item, dict) or not {"leader", "follower"} <= set(item) or \
                set(item) - {"leader", "follower", "scale", "offset"}:
            raise ConfigError("expected {leader, follower, scale?, offset?}", path=p, key=where)
        li = _joint_index(leader, item["leader"], f"{where}.leader", p)
        fi = _joint_index(follower, item["follower"], f"{where}.follower", p)
        scale, offset = item.get("scale", 1.0), item.get("offset", 0.0)
        for name, v in (("scale", scale), ("offset", offset)):
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ConfigError(f"{name} must be a number, got {v!r}", path=p, key=f"{where}.{name}")
        fj = follower.spec.joints[fi]
        f_unit = follower.spec.angle_unit.to_si if fj.is_revolute else follower.spec.length_unit.to_si
        if leader.spec.joints[li].type != fj.type:
            raise ConfigError("a revolute joint can only drive a revolute one (and prismatic a prismatic one)",
                              path=p, key=where)
        pairs.append(JointPair(li, fi, float(scale), float(offset) * f_unit))
    try:
        return JointMap(tuple(pairs))
    except ConfigError as exc:
        raise ConfigError(str(exc), path=p, key="pairs") from None


class Follower(Protocol):
    arm: Arm

    def read_joints(self) -> np.ndarray: ...
    def push(self, q: np.ndarray, t_origin: float | None) -> None: ...
    def stop(self) -> None: ...
    def stats(self) -> dict[str, Any]: ...

    @property
    def failure(self) -> str | None: ...


class RemoteFollower:
    """A follower served by ``robokin serve``: targets go to its ``target`` stream."""

    def __init__(self, remote: Any) -> None:
        self.remote, self.arm = remote, remote.arm

    def read_joints(self) -> np.ndarray:
        return self.remote.read_joints()

    def push(self, q: np.ndarray, t_origin: float | None) -> None:
        self.remote.send_target(q, t_origin)

    def stop(self) -> None:
        self.remote.stop()

    def stats(self) -> dict[str, Any]:
        return self.remote.stream_stats()

    @property
    def failure(self) -> str | None:
        """None: a served follower's errors come back as the server's (its stream holds by itself)."""
        return None


class LocalFollower:
    """A follower on this machine's bus (``--port``/``--sim``), followed by a :class:`TargetStream` here;
    ``on_event(line)`` hears of the stream braking and holding before an obstacle of the follower's workspace."""

    def __init__(self, session: Any, *, stale_s: float, rate_hz: float,
                 on_event: Callable[[str], None] | None = None) -> None:
        from robokin.remote.stream import TargetStream

        self.session, self.arm = session, session.arm
        say = on_event or (lambda line: None)
        self.stream = TargetStream(session, stale_s=stale_s, rate_hz=rate_hz,
                                   on_hold=lambda why: say(f"the follower braked and held: {why}"))

    def read_joints(self) -> np.ndarray:
        return self.session.read_joints()

    def push(self, q: np.ndarray, t_origin: float | None) -> None:
        self.stream.push(q, t_origin)

    def stop(self) -> None:
        self.stream.stop()

    def stats(self) -> dict[str, Any]:
        return self.stream.stats().as_dict()

    @property
    def failure(self) -> str | None:
        """The error that ended the follower's stream (its bus failed), else None."""
        return self.stream.error if self.stream.ended == "error" and not self.stream.active else None


@dataclass
class FollowResult:
    sent: int
    leader_samples: int
    ended: str
    follower: dict[str, Any]
    send_lag_median_ms: float | None


def run_follow(leader: Any, follower: Follower, jmap: JointMap, *, rate_hz: float, duration_s: float | None = None,
               stop_event: threading.Event | None = None, min_gap_s: float | None = None) -> FollowResult:
    """Stream ``leader``'s joints (a :class:`~robokin.remote.client.RemoteArm`, or a
    :class:`~robokin.remote.leader.LocalLeader`) to ``follower`` as they arrive, at most one target per
    ``min_gap_s`` (default 0.9 / ``rate_hz``; a local leader reading at ``rate_hz`` passes 0), until
    ``duration_s``, ``stop_event``, or the leader disappears; then the follower decelerates and holds (as it does
    by itself when the stream goes stale)."""
    stop_event = stop_event or threading.Event()
    q_hold = follower.read_joints()
    min_gap_s = 0.9 / rate_hz if min_gap_s is None else min_gap_s
    state = {"last": -1.0, "got": 0, "sent": 0}
    send_lags: list[float] = []

    def on_sample(msg: dict[str, Any]) -> None:
        state["got"] += 1
        now = time.monotonic()
        if now - state["last"] < min_gap_s or stop_event.is_set():
            return
        state["last"] = now
        q = jmap.apply(leader.arm.spec.from_config_units(np.asarray(msg["joints"], dtype=float)), q_hold,
                       follower.arm)
        follower.push(q, float(msg["t"]))
        send_lags.append(time.time() - float(msg["t"]))
        state["sent"] += 1

    leader.on_sample(on_sample)
    t_end = None if duration_s is None else time.monotonic() + duration_s
    ended = "duration"
    while not stop_event.wait(0.05):
        if t_end is not None and time.monotonic() >= t_end:
            break
        if leader.gone:
            ended = "leader gone"
            break
        if follower.failure is not None:
            ended = "follower failed"
            break
    else:
        ended = "stopped"
    stop_event.set()
    leader.remove_on_sample(on_sample)
    follower.stop()
    return FollowResult(state["sent"], state["got"], ended, follower.stats(),
                        round(float(np.median(send_lags)) * 1000, 3) if send_lags else None)
