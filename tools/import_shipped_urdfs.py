#!/usr/bin/env python3
"""(Re)write the shipped configs that come from public URDFs: ``configs/so101.yaml``, ``configs/so101_leader.yaml``,
``configs/so100.yaml``, ``configs/koch_v1_1.yaml`` and ``configs/openmanipulator_x_urdf.yaml``, from the copies in
``tests/data/urdf/`` (see its README for where each came from), with ``source:`` naming the repository, commit and
path, and the servo blocks the URDFs do not carry.

    python tools/import_shipped_urdfs.py           # write the five configs
    python tools/import_shipped_urdfs.py --check   # exit 1 if a config is not what this would write

tests/test_urdf_shipped.py runs the ``--check`` comparison, so a config edited by hand, or an importer change that
alters them, is noticed.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from robokin.atomic import write_text_atomic  # noqa: E402
from robokin.urdf import ConfigExtras, import_urdf  # noqa: E402

DATA = ROOT / "tests" / "data" / "urdf"
SO_NAMES = ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll")
GRIPPER_NOTE = ("The gripper (id 6, STS3215) is not a DH joint: the chain ends at the jaw's frame, so the config has "
                "no row or servo block for it and the arm's verbs never address id 6 (drive the jaw with "
                "`robokin servo PORT 6 …`).")
SO_VELOCITY_NOTE = ("max_velocity 180 deg/s per joint instead of the URDF's 10 rad/s (573 deg/s): an STS3215 does "
                    "not turn that fast (the simulator's top speed is 3000 steps/s, 264 deg/s).")
CALIBRATE_NOTE = "Zero ticks and directions depend on how the horns were mounted: run `robokin calibrate` first."


def _servos(model: str, zero_ticks: dict[str, int] | None = None) -> dict[str, dict[str, object]]:
    """The SO arms' servo blocks: ids 1-5 as LeRobot numbers them, one ``model``, optional zero ticks."""
    out: dict[str, dict[str, object]] = {}
    for k, joint in enumerate(SO_NAMES, start=1):
        out[joint] = {"id": k, "model": model}
        if zero_ticks and joint in zero_ticks:
            out[joint]["zero_tick"] = zero_ticks[joint]
    return out


@dataclass(frozen=True)
class Shipped:
    """One shipped arm: its config file, the URDF copy, the chain's tip, where the URDF came from, and extras."""

    config: str
    urdf: str
    tip: str
    name: str
    repo: str
    commit: str
    path: str
    description: str
    servos: dict[str, dict[str, object]] = field(default_factory=dict)
    bus: dict[str, object] | None = None
    comments: tuple[str, ...] = ()
    max_velocity: dict[str, float | None] = field(default_factory=dict)
    limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    tail: str = ""  # YAML appended as it stands (the calibration poses: what to say is not in a URDF)


FLOOR = """workspace:                   # the URDF's base link is where the arm stands, z up (its DH frame 0 may point
  frame: world                 # z down, as the SO-101's does): nothing of the arm below the table
  floor_z: 0
"""

OMX_POSES = """calibration:                 # the poses 'robokin calibrate' asks for, joints in config units (deg)
  # file: omx_calibration.yaml     # add once 'robokin calibrate ... --calibration FILE' has written it
  poses:
    - {name: home, joints: [0, 0, 0, 0],
       say: "upper arm straight up, forearm and hand level, pointing forward"}
    - {name: reach, joints: [30, 30, -30, 30],
       say: "turned 30 deg left, upper arm leaning 30 deg forward, forearm raised 30 deg, hand tipped 30 deg down"}
"""
KOCH_POSES = """calibration:                 # the poses 'robokin calibrate' asks for, joints in config units (deg)
  # file: koch_calibration.yaml    # add once 'robokin calibrate ... --calibration FILE' has written it
  poses:
    - {name: home, joints: [0, 0, 0, 0, 0],
       say: "upper arm straight up, forearm level pointing forward, gripper hanging straight down"}
    - {name: reach, joints: [30, 30, 30, 30, 30],
       say: "turned 30 deg left, upper arm leaning 30 deg forward, forearm tipped 30 deg down, gripper swung
             30 deg back toward the base, gripper rolled 30 deg counter-clockwise seen from above"}
"""


def _dxl(ids_models: list[tuple[str, int, str]]) -> dict[str, dict[str, object]]:
    return {joint: {"id": servo_id, "model": model} for joint, servo_id, model in ids_models}


SHIPPED = (
    Shipped("so101.yaml", "so101_new_calib.urdf", "gripper_frame_link", "so101", "TheRobotStudio/SO-ARM100",
            "fda892cba81032c46c40976a48c9ceadbf40a9ca", "Simulation/SO101/so101_new_calib.urdf",
            "SO-101 follower arm (TheRobotStudio SO-ARM100), 5 DOF to LeRobot's gripper_frame_link; gripper jaw "
            "not modelled", servos=_servos("STS3215"), bus={"baudrate": 1000000},
            max_velocity=dict.fromkeys(SO_NAMES, 180.0),
            comments=("Servos: Feetech STS3215, ids 1-5 as LeRobot sets them up (shoulder_pan 1, shoulder_lift 2, "
                      "elbow_flex 3, wrist_flex 4, wrist_roll 5), 1 Mbps; zero ticks at the centre (2048): the URDF's "
                      "zero pose is the middle of each joint's range, where LeRobot's calibration puts 2048.",
                      GRIPPER_NOTE, SO_VELOCITY_NOTE, CALIBRATE_NOTE)),
    Shipped("so101_leader.yaml", "so101_new_calib.urdf", "gripper_frame_link", "so101_leader",
            "TheRobotStudio/SO-ARM100", "fda892cba81032c46c40976a48c9ceadbf40a9ca",
            "Simulation/SO101/so101_new_calib.urdf",
            "SO-101 leader arm (TheRobotStudio SO-ARM100): the follower's kinematics, moved by hand; handle not "
            "modelled", servos=_servos("STS3215"), bus={"baudrate": 1000000},
            max_velocity=dict.fromkeys(SO_NAMES, 180.0),
            comments=("The leader is the follower's arm with a handle: same links, same joint names and limits, "
                      "ids 1-5 (the handle's trigger is id 6). Its servos are STS3215 with other gear ratios "
                      "inside (the kit's 1/147, 1/191 and 1/345 versions); the encoder reads the output shaft, so "
                      "on the bus they are STS3215s (model number 777, 4096 ticks a turn) and the config names them "
                      "so. Its torque stays off: it is a joint-angle sensor (`robokin follow`).",
                      GRIPPER_NOTE.replace("The gripper (id 6, STS3215)", "The trigger (id 6)"), CALIBRATE_NOTE)),
    Shipped("so100.yaml", "so100.urdf", "gripper", "so100", "TheRobotStudio/SO-ARM100",
            "fda892cba81032c46c40976a48c9ceadbf40a9ca", "Simulation/SO100/so100.urdf",
            "SO-100 arm (TheRobotStudio SO-ARM100), 5 DOF to the gripper link (the URDF has no tool-centre frame); "
            "jaw not modelled",
            servos=_servos("STS3215", {"shoulder_lift": 907, "elbow_flex": 3072, "wrist_flex": 2472}),
            bus={"baudrate": 1000000},
            limits={"wrist_roll": (-179.9, 179.9)},
            comments=("Servos: Feetech STS3215, ids 1-5 as LeRobot sets them up, 1 Mbps. The URDF's zero pose is at "
                      "the end of shoulder_lift's and elbow_flex's ranges ([0, 200.5] and [-180, 0] deg): their zero "
                      "ticks (and wrist_flex's) put the middle of the range at the centre tick 2048, as LeRobot's "
                      "calibration does, so every range fits one turn (an STS3215 has no multi-turn position mode). "
                      "wrist_roll's URDF range (±3.14158 rad) is 4095.99 ticks, one more than position mode holds: "
                      "written as ±179.9°.",
                      GRIPPER_NOTE, CALIBRATE_NOTE)),
    Shipped("koch_v1_1.yaml", "follower_arm_v1.1.urdf", "gripper_tcp", "koch_v1_1", "haosulab/ManiSkill",
            "d47cf9763a02df734eedd6d44e9c55873171d680", "mani_skill/assets/robots/koch/follower_arm_v1.1.urdf",
            "Koch v1.1 follower arm (ManiSkill's URDF), 5 DOF to gripper_tcp; gripper (joint_6, id 6 XL330-M288) "
            "not modelled",
            servos=_dxl([("joint_1", 1, "XL430-W250"), ("joint_2", 2, "XL430-W250"), ("joint_3", 3, "XL330-M288"),
                         ("joint_4", 4, "XL330-M288"), ("joint_5", 5, "XL330-M288")]),
            bus={"baudrate": 1000000, "protocol": 2},
            comments=("Joints as LeRobot names them: joint_1 shoulder_pan, joint_2 shoulder_lift, joint_3 elbow_flex, "
                      "joint_4 wrist_flex, joint_5 wrist_roll; servo ids and models as in LeRobot's Koch follower.",
                      "The servos' zero ticks and directions are not in the URDF: run `robokin calibrate` first."),
            tail=KOCH_POSES),
    Shipped("openmanipulator_x_urdf.yaml", "open_manipulator_x.urdf", "end_effector_link", "openmanipulator_x_urdf",
            "ROBOTIS-GIT/open_manipulator", "7d7e81b0d3da98f10346e39d7d090099bcec2af6",
            "open_manipulator_description/urdf/open_manipulator_x/open_manipulator_x.urdf",
            "ROBOTIS OpenManipulator-X from its URDF (branch feature-urdf), 4 DOF to end_effector_link; gripper not "
            "modelled",
            servos=_dxl([(f"joint{k}", 10 + k, "XM430-W350") for k in range(1, 5)]),
            bus={"port": "/dev/ttyUSB0", "baudrate": 1000000, "protocol": 2},
            max_velocity={f"joint{k}": None for k in range(1, 5)},
            comments=("max_velocity is left to the servos, as in configs/openmanipulator_x.yaml: the URDF's 4.8 rad/s "
                      "(275 deg/s) is above the XM430-W350's Velocity Limit (274.8 deg/s), which `move` refuses.",
                      "configs/openmanipulator_x.yaml is the hand-written table of the same arm: same link lengths, "
                      "zeros and signs; its world is 12 mm in front of and 17.5 mm below this one's, its tool frame "
                      "a quarter turn about x from end_effector_link (tests/test_urdf.py checks both).",),
            tail=OMX_POSES),
)


def config_text(arm: Shipped) -> str:
    """The config text the importer writes for ``arm``."""
    extras = ConfigExtras(source={"repo": arm.repo, "commit": arm.commit, "path": arm.path,
                                  "copy": f"tests/data/urdf/{arm.urdf}", "licence": "Apache-2.0"},
                          description=arm.description, servos=arm.servos, bus=arm.bus, comments=arm.comments,
                          max_velocity=arm.max_velocity, limits=arm.limits)
    return import_urdf(DATA / arm.urdf, tip=arm.tip, name=arm.name, extras=extras).text + arm.tail + FLOOR


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="compare instead of writing; exit 1 on a difference")
    args = p.parse_args(argv)
    stale = []
    for arm in SHIPPED:
        text = config_text(arm)
        target = ROOT / "configs" / arm.config
        if args.check:
            if not target.exists() or target.read_text(encoding="utf-8") != text:
                stale.append(arm.config)
        else:
            write_text_atomic(target, text)
            print(f"wrote configs/{arm.config}")
    if stale:
        print(f"not what tools/import_shipped_urdfs.py writes: {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
