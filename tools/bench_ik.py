#!/usr/bin/env python3
"""IK benchmark: success rate and time per solve on the benchmark arms, against roboticstoolbox if present.

    python3 tools/dev.py bench-ik                 # 1000 targets per arm and task (about 5-10 minutes)
    python3 tools/dev.py bench-ik --n 100 --arms ur5 panda

For each arm, N targets come from FK of joint vectors drawn uniformly inside the limits (fixed seed, so
every run solves the same targets). Each target is solved from the default seed (``Arm.ik_seed``; rtb gets the same
seed), position-only and as a full pose. A solve counts as a success when the result lies inside the
limits with position error < 0.1 mm and (for poses) orientation error < 1e-3 rad, as re-measured here by FK.
When roboticstoolbox-python is importable, its C++ ``ik_LM`` solves the same targets on a model built from
the same DH table, and the ratio of median times is printed. Prints a Markdown table (for BENCHMARKS.md).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
from rich.progress import Progress

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import robokin  # noqa: E402
from robokin.spec import Convention  # noqa: E402

ARMS = ["ur5", "puma560", "panda", "openmanipulator_x"]
POS_TOL_M = 1e-4
ROT_TOL_RAD = 1e-3
# rtb's tol bounds its squared residual E = ½eᵀe; its default 1e-6 accepts ~1 mm errors. 1e-9 meets 0.1 mm.
RTB_TOL = 1e-9
BATCH_REPEATS = 3


def targets_for(arm: robokin.Arm, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    Q = arm.lower + rng.random((n, arm.dof)) * (arm.upper - arm.lower)
    return arm.fk(Q)


def judge(arm: robokin.Arm, Q: np.ndarray, T: np.ndarray, pose: bool, ok: np.ndarray) -> np.ndarray:
    """Success as the issue defines it, re-measured by our FK (independent of the solver's own claim)."""
    T_got = arm.fk(Q)
    pos = np.linalg.norm(T_got[:, :3, 3] - T[:, :3, 3], axis=1)
    good = ok & (pos < POS_TOL_M) & arm.within_limits(Q, tol=1e-9)
    if pose:
        c = (np.einsum("bij,bij->b", T_got[:, :3, :3], T[:, :3, :3]) - 1) / 2
        good &= np.arccos(np.clip(c, -1, 1)) < ROT_TOL_RAD
    return good


def rtb_model(spec: robokin.ArmSpec):
    """The same DH table as a roboticstoolbox DHRobot, or None when the toolbox is not installed."""
    try:
        import roboticstoolbox as rtb
        from spatialmath import SE3
    except ImportError:
        return None
    links = []
    for j in spec.joints:
        kw = dict(a=j.a_m, alpha=j.alpha_rad, qlim=list(j.limits))
        if spec.convention is Convention.STANDARD:
            cls = rtb.RevoluteDH if j.is_revolute else rtb.PrismaticDH
        else:
            cls = rtb.RevoluteMDH if j.is_revolute else rtb.PrismaticMDH
        if j.is_revolute:
            links.append(cls(d=j.d_m, offset=j.theta_rad, **kw))
        else:
            links.append(cls(theta=j.theta_rad, offset=j.d_m, **kw))
    return rtb.DHRobot(links, name=spec.name, base=SE3(spec.T_world_base), tool=SE3(spec.T_flange_tool))


def bench_arm(name: str, n: int, seed: int, progress: Progress, with_rtb: bool) -> list[dict]:
    arm = robokin.load_arm(ROOT / "configs" / f"{name}.yaml")
    T = targets_for(arm, n, seed)
    rows = []
    robot = rtb_model(arm.spec) if with_rtb else None
    for pose in (False, True):
        task = "pose" if pose else "position"
        targets = T if pose else T[:, :3, 3]
        bar = progress.add_task(f"{name} {task}", total=n)
        times = np.empty(n)
        Q = np.empty((n, arm.dof))
        ok = np.zeros(n, dtype=bool)
        for i in range(n):
            t0 = time.perf_counter()
            res = arm.ik(targets[i])
            times[i] = time.perf_counter() - t0
            Q[i], ok[i] = res.q, res.success
            progress.advance(bar)
        good = judge(arm, Q, T, pose, ok)
        t_batch = float("inf")
        for _ in range(BATCH_REPEATS):  # best of a few: this machine's timing is noisy (a shared VM)
            t0 = time.perf_counter()
            out = arm.ik_batch(targets)
            t_batch = min(t_batch, time.perf_counter() - t0)
        good_batch = judge(arm, out.q, T, pose, out.success)
        row = {"arm": name, "task": task, "n": n, "success": float(good.mean()),
               "median_us": float(np.median(times) * 1e6), "p95_us": float(np.percentile(times, 95) * 1e6),
               "solves_per_s": float(n / times.sum()), "batch_success": float(good_batch.mean()),
               "batch_solves_per_s": float(n / t_batch)}
        if robot is not None:
            ets = robot.ets()
            mask = None if pose else np.array([1, 1, 1, 0, 0, 0.0])
            rt = np.empty(n)
            rq = np.empty((n, arm.dof))
            rok = np.zeros(n, dtype=bool)
            q0 = arm.ik_seed
            for i in range(n):
                Tt = T[i]
                t0 = time.perf_counter()
                sol = ets.ik_LM(Tt, q0=q0, mask=mask, tol=RTB_TOL)
                rt[i] = time.perf_counter() - t0
                rq[i], rok[i] = sol.q, bool(sol.success)
            row.update({"rtb_success": float(judge(arm, rq, T, pose, rok).mean()),
                        "rtb_median_us": float(np.median(rt) * 1e6), "rtb_p95_us": float(np.percentile(rt, 95) * 1e6),
                        "rtb_solves_per_s": float(n / rt.sum())})
            row["median_ratio"] = row["median_us"] / row["rtb_median_us"]
        rows.append(row)
        progress.remove_task(bar)
    return rows


def markdown(rows: list[dict]) -> str:
    has_rtb = any("rtb_median_us" in r for r in rows)
    head = ["arm", "task", "success", "median µs", "p95 µs", "solves/s", "ik_batch success", "ik_batch solves/s"]
    if has_rtb:
        head += ["rtb success", "rtb median µs", "rtb solves/s", "median ÷ rtb"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["arm"], r["task"], f"{100 * r['success']:.1f}%", f"{r['median_us']:.0f}", f"{r['p95_us']:.0f}",
                 f"{r['solves_per_s']:.0f}", f"{100 * r['batch_success']:.1f}%", f"{r['batch_solves_per_s']:.0f}"]
        if has_rtb:
            if "rtb_median_us" in r:
                cells += [f"{100 * r['rtb_success']:.1f}%", f"{r['rtb_median_us']:.0f}",
                          f"{r['rtb_solves_per_s']:.0f}", f"{r['median_ratio']:.1f}×"]
            else:
                cells += ["-"] * 4
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=1000, help="targets per arm and task (default 1000)")
    ap.add_argument("--arms", nargs="+", default=ARMS, choices=[*ARMS, "widowx_250_6dof", "scara_cobra600"])
    ap.add_argument("--seed", type=int, default=2026, help="seed of the random joint vectors (default 2026)")
    ap.add_argument("--no-rtb", action="store_true", help="skip roboticstoolbox even when installed")
    ap.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    args = ap.parse_args()
    rows: list[dict] = []
    with Progress(transient=True) as progress:
        for name in args.arms:
            rows += bench_arm(name, args.n, args.seed, progress, not args.no_rtb)
    print(f"robokin {robokin.__version__}, Python {platform.python_version()}, numpy {np.__version__}, "
          f"{platform.machine()}, {platform.processor() or platform.platform()}")
    print(markdown(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
