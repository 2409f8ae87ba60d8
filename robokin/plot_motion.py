"""A motion as play would run it: joint values, velocities and accelerations over time with the limits and the
keyframes marked, and the tool path in 3D. matplotlib's Agg canvas (headless, no pyplot state); PNG or SVG by
the file's extension, written atomically."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np

from robokin.arm import Arm
from robokin.motion import Motion, _umask
from robokin.teach import joint_limits, plan_play

SAMPLES_PER_S = 200


def _start_q(arm: Arm, motion: Motion) -> np.ndarray:
    """Where IK of xyz keyframes starts without an arm to read: the first joint keyframe, else the IK seed."""
    for k in motion.keyframes_si(arm):
        if k.q is not None:
            return k.q
    return arm.ik_seed


def plot_motion(motion: Motion, arm: Arm, path: str | Path, *, speed: float = 1.0) -> str:
    """Draw ``motion`` for ``arm`` to ``path`` (.png or .svg); returns a note (e.g. the limits it breaks)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    v_max, a_max = joint_limits(arm)
    _, key_q, plan = plan_play(arm, v_max, a_max, motion, _start_q(arm, motion), speed, enforce=False)
    T = max(plan.duration_s, 1e-3)
    t = np.unique(np.concatenate([np.linspace(0.0, T, max(50, int(T * SAMPLES_PER_S))), plan.arrive_s]))
    f = motion.joint_factors(arm)  # file units per SI: divide SI by f
    spec = arm.spec
    unit = [spec.angle_unit.value if j.is_revolute else spec.length_unit.value for j in spec.joints]
    fig = Figure(figsize=(14, 9), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, 2, width_ratios=[1.5, 1])
    axes = [fig.add_subplot(grid[i, 0]) for i in range(3)]
    colors = [f"C{i % 10}" for i in range(arm.dof)]
    titles = ("joint values", "velocities", "accelerations")
    limits = ((arm.lower, arm.upper), (-v_max, v_max), (-a_max, a_max))
    sfx = ("", "/s", "/s²")
    for nu, ax in enumerate(axes):
        y = plan.evaluate(t, nu) / f
        for j in range(arm.dof):
            ax.plot(t, y[:, j], color=colors[j], label=f"{arm.joint_names[j]} [{unit[j]}{sfx[nu]}]")
            for lim in limits[nu]:
                ax.axhline(lim[j] / f[j], color=colors[j], linestyle="--", linewidth=0.8, alpha=0.6)
        for ta, name in zip(plan.arrive_s, plan.names):
            ax.axvline(ta, color="0.6", linestyle=":", linewidth=0.8)
            if nu == 0:
                ax.annotate(name, (ta, 1.0), xycoords=("data", "axes fraction"), fontsize=7, rotation=90,
                            va="top", ha="right")
        if nu == 0:
            ax.plot(plan.arrive_s, key_q / f, "ko", markersize=3)
            if motion.has_capture and motion.keyframes == ():
                ax.plot(motion.samples_t - motion.samples_t[0], motion.samples_joints, ".", color="0.5",
                        markersize=1.5, label="recorded samples")
        ax.set_title(f"{titles[nu]} (dashed: limits)", fontsize=10)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper right")
    ax3 = fig.add_subplot(grid[:, 1], projection="3d")
    P = arm.fk(plan.evaluate(t))[:, :3, 3] / spec.length_unit.to_si
    K = arm.fk(key_q)[:, :3, 3] / spec.length_unit.to_si
    ax3.plot(P[:, 0], P[:, 1], P[:, 2], color="C0", label="tool path")
    ax3.scatter(K[:, 0], K[:, 1], K[:, 2], color="k", s=12, label="keyframes")
    for p, name in zip(K, plan.names):
        ax3.text(p[0], p[1], p[2], f" {name}", fontsize=7)
    ax3.scatter(*P[0], color="g", s=30, marker="^", label="start")
    lu = spec.length_unit.value
    ax3.set_xlabel(f"x [{lu}]")
    ax3.set_ylabel(f"y [{lu}]")
    ax3.set_zlabel(f"z [{lu}]")
    span = np.ptp(P, axis=0).max() / 2 or 1.0
    mid = (P.max(axis=0) + P.min(axis=0)) / 2
    ax3.set_xlim(mid[0] - span, mid[0] + span)
    ax3.set_ylim(mid[1] - span, mid[1] + span)
    ax3.set_zlim(mid[2] - span, mid[2] + span)
    ax3.legend(fontsize=8)
    ax3.set_title("tool path (world frame)", fontsize=10)
    worst = max(plan.velocity_ratio, plan.acceleration_ratio)
    note = "" if worst <= 1 + 1e-6 else (f"breaks a limit: {100 * plan.velocity_ratio:.0f} % of a velocity, "
                                         f"{100 * plan.acceleration_ratio:.0f} % of an acceleration limit")
    fig.suptitle(f"{arm.name}: {Path(motion.path).name if motion.path else 'motion'} — {len(key_q)} keyframes, "
                 f"{plan.duration_s:.2f} s at speed {speed:g}; peak {100 * plan.velocity_ratio:.0f} % of a velocity "
                 f"and {100 * plan.acceleration_ratio:.0f} % of an acceleration limit")
    _save(fig, Path(path))
    return note


def _save(fig, path: Path) -> None:
    fmt = path.suffix.lower().lstrip(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".{fmt}", dir=path.parent)
    os.close(fd)
    try:
        os.chmod(tmp, 0o666 & ~_umask())
        fig.savefig(tmp, format=fmt, dpi=100)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
