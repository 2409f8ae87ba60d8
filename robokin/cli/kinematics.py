"""CLI verbs of the arm model alone (no bus): ``check`` (a config's DH table, limits and reach), ``fk`` and
``ik``. Values in the config's units."""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from typing import Any

import numpy as np
from rich.table import Table

from robokin.arm import Arm, load_arm
from robokin.cli.common import EXIT_FAILED, EXIT_OK, CliError, Units, check_finite, emit_json, fmt_number, round_out
from robokin.cli.console import console
from robokin.ik.result import IKOptions, IKResult, Solver
from robokin.model.transforms import pose_from_xyz_rpy, rpy_from_rotation
from robokin.workspace import (
    WorkspaceError,
    blocked,
    check_pose,
    prefer_clear,
    require_clear_target,
    workspace_of,
)


# ---------------------------------------------------------------------------- check
def _check_servo_models(arm: Arm) -> None:
    """Every configured servo model must be one the drivers have a control table for, of one vendor (and no
    ``bus.protocol`` on a Feetech bus)."""
    from robokin.servos.mapping import servo_vendor

    servo_vendor(arm.spec)


def cmd_check(args: argparse.Namespace) -> int:
    arm = load_arm(args.config)
    _check_servo_models(arm)
    u = Units(arm)
    spec = arm.spec
    centre = arm.reach_centre_m
    closed = arm.closed_form_name() or "none (numerical)"
    if args.json:
        emit_json({
            "name": spec.name, "valid": True, "dof": arm.dof, "convention": spec.convention.value,
            "units": u.dict(), "source": spec.source,
            "joints": [{
                "name": j.name, "type": j.type.value, "a": u.len_out(j.a_m),
                "alpha": round_out(j.alpha_rad / u.rad_per), "d": u.len_out(j.d_m),
                "theta": round_out(j.theta_rad / u.rad_per),
                "limits": [round_out(v / (u.rad_per if j.is_revolute else u.m_per)) for v in j.limits],
                "servo": None if j.servo is None else {"id": j.servo.id, "model": j.servo.model},
            } for j in spec.joints],
            "reach": u.len_out(arm.reach_m), "reach_centre": [u.len_out(v) for v in centre],
            "closed_form": closed,
            "workspace": None if spec.workspace is None else spec.workspace.as_dict(u.length),
        })
        return EXIT_OK
    con = console()
    con.print(f"[bold]{spec.name}[/bold]: valid config, {arm.dof} joints, {spec.convention.value} DH, "
              f"units {u.length.value} / {u.angle.value}")
    if spec.description:
        con.print(f"  {spec.description}")
    if spec.source:
        con.print(f"  source: {spec.source}")
    table = Table(title="DH table (config units)", title_justify="left")
    for col in ("#", "joint", "type", f"a [{u.length.value}]", f"alpha [{u.angle.value}]",
                f"d [{u.length.value}]", f"theta [{u.angle.value}]", "limits", "servo"):
        table.add_column(col, justify="right" if col not in ("joint", "type", "servo", "limits") else "left")
    for i, j in enumerate(spec.joints):
        unit = u.joint_unit(i)
        lim = [v / (u.rad_per if j.is_revolute else u.m_per) for v in j.limits]
        servo = "-" if j.servo is None else f"id {j.servo.id} {j.servo.model}"
        table.add_row(str(i + 1), j.name, j.type.value, fmt_number(j.a_m / u.m_per),
                      fmt_number(j.alpha_rad / u.rad_per), fmt_number(j.d_m / u.m_per),
                      fmt_number(j.theta_rad / u.rad_per),
                      f"[{fmt_number(lim[0])}, {fmt_number(lim[1])}] {unit}", servo)
    con.print(table)
    con.print(f"reach: {fmt_number(arm.reach_m / u.m_per)} {u.length.value} from the first joint at "
              f"[{', '.join(f'{v / u.m_per:.6g}' for v in centre)}] {u.length.value} (an upper bound)")
    con.print(f"closed-form IK: {closed}")
    ws_lines = ["none"] if spec.workspace is None else spec.workspace.describe(u.length)
    frame = spec.workspace.frame.value if spec.workspace is not None else "base"
    con.print(f"workspace ({frame} frame): {'; '.join(ws_lines)}")
    if spec.bus.port or spec.bus.baudrate or spec.bus.protocol:
        con.print(f"bus: port {spec.bus.port or '-'}, {spec.bus.baudrate or '-'} bit/s, "
                  f"protocol {spec.bus.protocol or '-'}")
    return EXIT_OK


# ---------------------------------------------------------------------------- fk
def _pose_json(u: Units, T: np.ndarray) -> dict[str, Any]:
    return {"position": [u.len_out(v) for v in T[:3, 3]],
            "rotation": [[round_out(v) for v in row] for row in T[:3, :3]],
            "rpy": [round_out(v / u.rad_per) for v in rpy_from_rotation(T[:3, :3])]}


def cmd_fk(args: argparse.Namespace) -> int:
    arm = load_arm(args.config)
    u = Units(arm)
    check_finite("joint values", args.joints)
    q = u.q_in(args.joints, "joint values")
    if not args.ignore_limits:
        u.check_limits(q, "joint values")
    F = arm.frames(q)
    T = F[-1]
    if args.json:
        out = _pose_json(u, T)
        out["joints"] = u.q_out(q)
        out["frames"] = [{"name": name, **_pose_json(u, Fi)} for name, Fi in zip(arm.frame_names(), F)]
        out["units"] = u.dict()
        emit_json(out)
        return EXIT_OK
    con = console()
    pos = ", ".join(fmt_number(v / u.m_per) for v in T[:3, 3])
    rpy = ", ".join(fmt_number(v / u.rad_per) for v in rpy_from_rotation(T[:3, :3]))
    con.print(f"tool position: [{pos}] {u.length.value}")
    con.print(f"tool rpy:      [{rpy}] {u.angle.value}")
    table = Table(title="frames (world)", title_justify="left")
    for col in ("frame", f"x [{u.length.value}]", f"y [{u.length.value}]", f"z [{u.length.value}]",
                f"roll [{u.angle.value}]", f"pitch [{u.angle.value}]", f"yaw [{u.angle.value}]"):
        table.add_column(col, justify="left" if col == "frame" else "right")
    for name, Fi in zip(arm.frame_names(), F):
        rp = rpy_from_rotation(Fi[:3, :3]) / u.rad_per
        table.add_row(name, *(fmt_number(v / u.m_per) for v in Fi[:3, 3]), *(fmt_number(v) for v in rp))
    con.print(table)
    return EXIT_OK


# ---------------------------------------------------------------------------- ik
def _prefer_clear(arm: Arm, target: np.ndarray, q0: np.ndarray | None, res: IKResult, overrides: dict[str, Any],
                  listed: bool) -> tuple[IKResult, str | None]:
    """IK's answer, or, with a config ``workspace:`` where that one puts a link into an obstacle, the nearest
    solution that does not (the solutions listed clear first); and why none is clear (one line), else None."""
    ws = workspace_of(arm)
    if ws is None or not res.success:
        return res, None
    try:
        require_clear_target(arm, target)
    except WorkspaceError as exc:
        return res, str(exc)
    seed = arm.ik_seed if q0 is None else q0
    sols = res.solutions
    if not listed:
        if not blocked(arm, res.q[None], ws)[0]:
            return res, None
        sols = arm.ik(target, q0, options=IKOptions(), all_solutions=True, **overrides).solutions or (res.q,)
    ordered = prefer_clear(arm, list(sols), ws, seed)
    v = check_pose(arm, ordered[0], ws)
    if v is not None:
        return res, "no joint values reach the target clear of the workspace: " + v.message(arm.spec.length_unit)
    return replace(res, q=ordered[0], solutions=tuple(ordered) if listed else res.solutions), None


def cmd_ik(args: argparse.Namespace) -> int:
    if not args.timeout > 0:
        raise CliError(f"--timeout must be > 0, got {args.timeout}")
    if args.searches < 1:
        raise CliError(f"--searches must be >= 1, got {args.searches}")
    arm = load_arm(args.config)
    u = Units(arm)
    xyz = [args.x, args.y, args.z]
    check_finite("target", xyz)
    p_m = np.array(xyz) * u.m_per
    target: np.ndarray = p_m
    if args.rpy is not None:
        check_finite("--rpy", args.rpy)
        target = pose_from_xyz_rpy(p_m, np.array(args.rpy) * u.rad_per)
    q0 = None
    if args.seed is not None:
        check_finite("--seed", args.seed)
        q0 = u.check_limits(u.q_in(args.seed, "--seed"), "--seed")
    overrides: dict[str, Any] = {"solver": Solver(args.solver), "timeout_s": args.timeout}
    if args.tol is not None:
        if not args.tol > 0:
            raise CliError(f"--tol must be > 0, got {args.tol}")
        overrides["tol_m"] = args.tol * u.m_per
    if args.all:
        overrides["max_searches"] = args.searches
    res = arm.ik(target, q0, options=IKOptions(), all_solutions=args.all, **overrides)
    res, blocked_by = _prefer_clear(arm, target, q0, res, overrides, args.all)
    T = arm.fk(res.q)
    out = {
        "success": bool(res.success),
        "joints": u.q_out(res.q),
        "position_error": None if math.isnan(res.position_error) else u.len_out(res.position_error),
        "orientation_error": None if res.orientation_error is None or math.isnan(res.orientation_error)
        else round_out(res.orientation_error / u.rad_per),
        "position": [u.len_out(v) for v in T[:3, 3]],
        "target": [round_out(v) for v in xyz],
        "iterations": res.iterations, "searches": res.searches, "method": res.method,
        "reason": res.reason if res.success else arm.ik_failure(target, res), "units": u.dict(),
    }
    if args.all:
        out["solutions"] = [u.q_out(s) for s in res.solutions]
        out["solutions_blocked"] = [bool(b) for b in blocked(arm, np.array(res.solutions).reshape(-1, arm.dof),
                                                              workspace_of(arm))]
    out["blocked_by"] = blocked_by
    if args.json:
        emit_json(out)
        if not res.success or blocked_by:
            print(f"robokin ik: {out['reason'] if not res.success else blocked_by}", file=sys.stderr)
        return EXIT_OK if res.success and not blocked_by else EXIT_FAILED
    if not res.success:
        raise CliError(out["reason"], EXIT_FAILED)
    if blocked_by:
        raise CliError(blocked_by, EXIT_FAILED)
    con = console()
    err = f"{res.position_error / u.m_per:.3g} {u.length.value}"
    if res.orientation_error is not None:
        err += f", orientation error {res.orientation_error / u.rad_per:.3g} {u.angle.value}"
    con.print(f"{arm.name}: solved ({res.method}, {res.iterations} iterations, position error {err})")
    for i, (name, v) in enumerate(zip(arm.joint_names, out["joints"])):
        con.print(f"  {name:<16} {fmt_number(v):>12} {u.joint_unit(i)}")
    con.print(f"tool at [{', '.join(fmt_number(v) for v in out['position'])}] {u.length.value}")
    if args.all:
        con.print(f"{len(res.solutions)} distinct solution(s), clear of the workspace first, then nearest the seed:")
        for s in out["solutions"]:
            con.print("  [" + ", ".join(fmt_number(v) for v in s) + "]")
    return EXIT_OK


def add_kinematics_verbs(sub: Any) -> None:
    c = sub.add_parser("check", help="validate a config; print its DH table, limits and reach",
                       description="Validate an arm config and print its DH table, joint limits and reach.")
    c.add_argument("config", metavar="CONFIG", help="arm config (YAML)")
    c.add_argument("--json", action="store_true", help="machine-readable output")
    c.set_defaults(func=cmd_check)

    f = sub.add_parser("fk", help="tool pose (and every link frame) for given joint values",
                       description="Forward kinematics: the tool pose and every link frame for joint values "
                                   "Q1 … Qn in the config's units (angle unit for revolute joints, length "
                                   "unit for prismatic ones).")
    f.add_argument("config", metavar="CONFIG", help="arm config (YAML)")
    f.add_argument("joints", metavar="Q", type=float, nargs="+", help="one value per joint")
    f.add_argument("--ignore-limits", action="store_true", help="allow joint values outside the limits")
    f.add_argument("--json", action="store_true",
                   help='print {"position", "rotation", "rpy", "joints", "frames", "units"}')
    f.set_defaults(func=cmd_fk)

    i = sub.add_parser("ik", help="joint values that put the tool at X Y Z (and --rpy)",
                       description="Inverse kinematics. Position-only unless --rpy gives the tool's "
                                   "orientation (roll pitch yaw, R = Rz(yaw)·Ry(pitch)·Rx(roll)). The search "
                                   "starts at --seed (default: the middle of every joint's range) and "
                                   "returns the solution nearest it. Exit 1 if the target cannot be reached.")
    i.add_argument("config", metavar="CONFIG", help="arm config (YAML)")
    i.add_argument("x", metavar="X", type=float, help="target x (config length unit)")
    i.add_argument("y", metavar="Y", type=float, help="target y")
    i.add_argument("z", metavar="Z", type=float, help="target z")
    i.add_argument("--rpy", metavar=("R", "P", "Y"), type=float, nargs=3, help="tool orientation")
    i.add_argument("--seed", metavar="Q", type=float, nargs="+",
                   help="start (and nearest-to) joint values, one per joint, inside the limits")
    i.add_argument("--all", action="store_true",
                   help="list every distinct solution found (every closed-form branch, or the distinct "
                        "ones of a longer numerical search)")
    i.add_argument("--searches", type=int, default=30, metavar="N",
                   help="with --all: numerical searches to run (default 30)")
    i.add_argument("--solver", choices=[s.value for s in Solver], default="lm",
                   help="lm: damped least squares (default); newton: pseudo-inverse Newton steps")
    i.add_argument("--tol", type=float, metavar="LEN", help="position tolerance (default 1e-6 m)")
    i.add_argument("--timeout", type=float, default=1.0, metavar="S", help="time limit in s (default 1)")
    i.add_argument("--json", action="store_true",
                   help='print {"success", "joints", "position_error", "orientation_error", "position", …}')
    i.set_defaults(func=cmd_ik)
