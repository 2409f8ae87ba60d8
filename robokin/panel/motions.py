"""Motions for the panel: a MOTION.yaml of joint keyframes, loaded, saved (atomically) and planned into one
:class:`~robokin.planning.Trajectory` that ``session.follow`` streams.

A small interface of its own until ``robokin.motion`` lands; the file it reads and writes::

    name: wave
    arm: openmanipulator_x          # optional; checked against the config
    keyframes:                      # joint values in the config's units, one per joint
      - joints: [0, -30, 20, 10]
        duration: 1.5               # optional: seconds from the previous keyframe (default: as fast as the
      - joints: [40, -30, 20, 10]   #   joints' velocity and acceleration limits allow)

Every segment is a synchronised minimum-jerk move from rest to rest inside the joint limits
(``robokin.planning.joint_move``), the first from where the arm is.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from robokin.arm import Arm
from robokin.errors import ConfigError
from robokin.planning import Trajectory, joint_move


@dataclass(frozen=True)
class Keyframe:
    """Joint values (rad / m) and the time to reach them from the previous keyframe (None: the limits')."""

    q: np.ndarray
    duration_s: float | None = None


@dataclass(frozen=True)
class Motion:
    name: str
    keyframes: tuple[Keyframe, ...]

    def __post_init__(self) -> None:
        if not self.keyframes:
            raise ConfigError("a motion needs at least one keyframe")


def load_motion(path: str | Path, arm: Arm) -> Motion:
    """Read a MOTION.yaml for ``arm``; one-line :class:`ConfigError` on anything wrong (file, key, value)."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read the motion: {exc.strerror}", path=path) from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"not valid YAML: {exc}".splitlines()[0], path=path) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("keyframes"), list):
        raise ConfigError("a motion is a mapping with a 'keyframes' list", path=path)
    unknown = set(doc) - {"name", "arm", "keyframes"}
    if unknown:
        raise ConfigError(f"unknown key {sorted(unknown)[0]!r}; valid keys: name, arm, keyframes", path=path)
    if not doc["keyframes"]:
        raise ConfigError("a motion needs at least one keyframe", path=path, key="keyframes")
    if doc.get("arm") not in (None, arm.name):
        raise ConfigError(f"the motion is for arm {doc['arm']!r}, this config is {arm.name!r}", path=path,
                          key="arm")
    frames = []
    for i, kf in enumerate(doc["keyframes"]):
        key = f"keyframes[{i}]"
        if not isinstance(kf, dict) or "joints" not in kf or set(kf) - {"joints", "duration"}:
            raise ConfigError("a keyframe is {joints: [...], duration: S (optional)}", path=path, key=key)
        values = kf["joints"]
        if not isinstance(values, list) or len(values) != arm.dof or \
                not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise ConfigError(f"{arm.dof} numbers ({', '.join(arm.joint_names)}) in the config's units",
                              path=path, key=f"{key}.joints")
        q = arm.spec.from_config_units(np.array(values, dtype=float))
        bad = ~((q >= arm.lower - 1e-9) & (q <= arm.upper + 1e-9))
        if bad.any():
            j = int(np.argmax(bad))
            raise ConfigError(f"{arm.joint_names[j]} = {values[j]} is outside its limits", path=path,
                              key=f"{key}.joints[{j}]")
        dur = kf.get("duration")
        if dur is not None and not (isinstance(dur, (int, float)) and dur > 0):
            raise ConfigError(f"duration must be > 0 s, got {dur!r}", path=path, key=f"{key}.duration")
        frames.append(Keyframe(q, None if dur is None else float(dur)))
    return Motion(str(doc.get("name") or path.stem), tuple(frames))


def save_motion(motion: Motion, path: str | Path, arm: Arm) -> None:
    """Write ``motion`` as MOTION.yaml (config units), atomically: a temp file, then os.replace."""
    path = Path(path)
    doc = {"name": motion.name, "arm": arm.name, "keyframes": []}
    for kf in motion.keyframes:
        item: dict = {"joints": [round(float(v), 6) for v in arm.spec.to_config_units(kf.q)]}
        if kf.duration_s is not None:
            item["duration"] = kf.duration_s
        doc["keyframes"].append(item)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w") as f:
            yaml.safe_dump(doc, f, sort_keys=False, default_flow_style=None)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def plan_motion(motion: Motion, arm: Arm, q_start: np.ndarray, v_max: np.ndarray, a_max: np.ndarray,
                rate_hz: float) -> Trajectory:
    """One trajectory from ``q_start`` through every keyframe (rest at each), inside the limits."""
    t_all, q_all = [np.zeros(1)], [np.asarray(q_start, dtype=float)[None, :]]
    q_prev, t_end = np.asarray(q_start, dtype=float), 0.0
    for kf in motion.keyframes:
        seg = joint_move(arm, q_prev, kf.q, v_max, a_max, rate_hz, kf.duration_s)
        t_all.append(t_end + seg.t_s[1:])
        q_all.append(seg.q[1:])
        t_end += seg.duration_s
        q_prev = kf.q
    return Trajectory(np.concatenate(t_all), np.concatenate(q_all))
