"""The shipped configs imported from public URDFs (configs/so101.yaml, so101_leader.yaml, so100.yaml,
koch_v1_1.yaml, openmanipulator_x_urdf.yaml): what tools/import_shipped_urdfs.py writes, their ``source:`` names the
copied file by SHA-256, their FK equals the URDF's by the independent evaluator, and they move on the simulated
bus (Dynamixel and Feetech)."""

from __future__ import annotations

import hashlib
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import yaml

from robokin import Arm, load_arm_spec
from robokin.workspace import WorkspaceFrame, check_pose
from tests.conftest import CONFIGS, ROOT
from tests.urdf_reference import reference_fk
from tools import import_shipped_urdfs as shipped

ARMS = {arm.config: arm for arm in shipped.SHIPPED}


def test_the_configs_are_what_the_importer_writes():
    assert shipped.main(["--check"]) == 0


@pytest.mark.parametrize("config", sorted(ARMS))
def test_source_names_the_urdf_and_fk_is_its_fk(config):
    arm = ARMS[config]
    path = CONFIGS / config
    source = yaml.safe_load(path.read_text())["source"]
    data = (ROOT / "tests" / "data" / "urdf" / arm.urdf).read_bytes()
    assert source["sha256"] == hashlib.sha256(data).hexdigest()
    assert (source["file"], source["tip"], source["commit"], source["repo"]) == (arm.urdf, arm.tip, arm.commit,
                                                                               arm.repo)
    robot = Arm(load_arm_spec(path))
    rng = np.random.default_rng(11)
    for k in range(200):
        q = np.zeros(robot.dof) if k == 0 else rng.uniform(-math.pi, math.pi, robot.dof)
        T = robot.fk(q)
        T_ref = reference_fk(data, source["base"], source["tip"], dict(zip(robot.joint_names, q)))
        assert np.linalg.norm(T[:3, 3] - T_ref[:3, 3]) <= 1e-9
        assert np.linalg.norm(T[:3, :3] - T_ref[:3, :3]) / math.sqrt(2) <= 1e-9


def test_servo_blocks():
    """Koch v1.1 and OpenManipulator-X are Dynamixel arms; SO-100, SO-101 and its leader have STS3215s at ids 1-5
    (shoulder_pan 1 … wrist_roll 5; the gripper, id 6, is not a DH joint and has no block)."""
    models = {c: [j.servo.model if j.servo else None for j in load_arm_spec(CONFIGS / c).joints] for c in ARMS}
    assert models["koch_v1_1.yaml"] == ["XL430-W250", "XL430-W250", "XL330-M288", "XL330-M288", "XL330-M288"]
    assert models["openmanipulator_x_urdf.yaml"] == ["XM430-W350"] * 4
    for c in ("so101.yaml", "so101_leader.yaml", "so100.yaml"):
        spec = load_arm_spec(CONFIGS / c)
        assert models[c] == ["STS3215"] * 5
        assert [(j.name, j.servo.id) for j in spec.joints] == [("shoulder_pan", 1), ("shoulder_lift", 2),
                                                               ("elbow_flex", 3), ("wrist_flex", 4), ("wrist_roll", 5)]
        assert spec.bus.protocol is None


@pytest.mark.parametrize(("config", "target"), [("koch_v1_1.yaml", ("150", "50", "150")),
                                                ("openmanipulator_x_urdf.yaml", ("200", "0", "100")),
                                                ("so101.yaml", ("200", "0", "150")),
                                                ("so100.yaml", ("150", "0", "150"))])
def test_check_and_move_on_the_simulated_bus(config, target):
    for argv in (["check", str(CONFIGS / config)], ["move", str(CONFIGS / config), *target, "--sim"]):
        r = subprocess.run([sys.executable, "-m", "robokin", *argv], capture_output=True, text=True, cwd=ROOT,
                           timeout=300)
        assert r.returncode == 0, (argv, r.stderr)
    assert "reached" in r.stdout


@pytest.mark.parametrize("config", sorted(ARMS))
def test_the_table_is_a_floor_the_arm_may_not_enter(config):
    """The URDF's base link is where the arm stands, z up, while its DH frame 0 may point down (the SO-101's):
    every shipped import has ``workspace: {frame: world, floor_z: 0}``, so a target under the table is refused
    before a bus opens and the arm at home is clear of the floor. (In the base frame the same floor would put the
    SO-101's whole arm below it.)"""
    arm = Arm(load_arm_spec(CONFIGS / config))
    ws = arm.spec.workspace
    assert ws is not None and ws.frame is WorkspaceFrame.WORLD and ws.floor_z_m == 0.0
    assert check_pose(arm, arm.home_q(), ws) is None
    r = subprocess.run([sys.executable, "-m", "robokin", "move", str(CONFIGS / config), "150", "0", "-30", "--sim"],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 1 and "below the floor" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    if config.startswith("so101"):
        assert check_pose(arm, arm.home_q(), replace(ws, frame=WorkspaceFrame.BASE)) is not None
