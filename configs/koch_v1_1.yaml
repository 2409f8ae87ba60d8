# koch: imported by `robokin import-urdf` from follower_arm_v1.1.urdf, links base_link -> gripper_tcp.
# Joint values are the URDF's (same zero, same sign, same names): theta of a revolute row and d of a
# prismatic one hold the offset that makes 0 the URDF's zero pose. base: is the URDF base link -> DH frame 0,
# tool: the last DH frame -> the tip link; FK equals the URDF's (checked on import to 1e-9 m and rad).
# Fixed joints folded into the rows: fixed_joint, gripper_tcp_joint.
# Joints as LeRobot names them: joint_1 shoulder_pan, joint_2 shoulder_lift, joint_3 elbow_flex, joint_4 wrist_flex,
# joint_5 wrist_roll; servo ids and models as in LeRobot's Koch follower.
# The servos' zero ticks and directions are not in the URDF: run `robokin calibrate` first.
name: koch_v1_1
description: "Koch v1.1 follower arm (ManiSkill's URDF), 5 DOF to gripper_tcp; gripper (joint_6, id 6 XL330-M288) not modelled"
source:
  file: follower_arm_v1.1.urdf
  sha256: "73584479b44e1806456100f00e368637c9b23ff323de7ec02d19808d3afdb776"
  base: base_link
  tip: gripper_tcp
  repo: haosulab/ManiSkill
  commit: d47cf9763a02df734eedd6d44e9c55873171d680
  path: mani_skill/assets/robots/koch/follower_arm_v1.1.urdf
  copy: tests/data/urdf/follower_arm_v1.1.urdf
  licence: Apache-2.0
units: {length: mm, angle: deg}
convention: standard
base: {xyz: [5.766, -40.523, 0], rpy: [0, 0, 0]}
tool: {xyz: [0, 0, 0], rpy: [0, 0, -180]}
joints:
  - {name: joint_1, type: revolute, a: 0, alpha: 90, d: 53.947, theta: 90, limits: [-179.9998479605, 179.9998479605], servo: {id: 1, model: XL430-W250}}
  - {name: joint_2, type: revolute, a: -109.449971115, alpha: 0, d: 0, theta: -82.1487788943, limits: [-179.9998479605, 179.9998479605], servo: {id: 2, model: XL430-W250}}
  - {name: joint_3, type: revolute, a: -100.536694222, alpha: 0, d: 0, theta: 80.6435020061, limits: [-179.9998479605, 179.9998479605], servo: {id: 3, model: XL330-M288}}
  - {name: joint_4, type: revolute, a: 0.37, alpha: -90, d: 1.67, theta: 1.5052768882, limits: [-179.9998479605, 179.9998479605], servo: {id: 4, model: XL330-M288}}
  - {name: joint_5, type: revolute, a: 8, alpha: 0, d: -109.779, theta: 90, limits: [-179.9998479605, 179.9998479605], servo: {id: 5, model: XL330-M288}}
bus: {baudrate: 1000000, protocol: 2}
calibration:                 # the poses 'robokin calibrate' asks for, joints in config units (deg)
  # file: koch_calibration.yaml    # add once 'robokin calibrate ... --calibration FILE' has written it
  poses:
    - {name: home, joints: [0, 0, 0, 0, 0],
       say: "upper arm straight up, forearm level pointing forward, gripper hanging straight down"}
    - {name: reach, joints: [30, 30, 30, 30, 30],
       say: "turned 30 deg left, upper arm leaning 30 deg forward, forearm tipped 30 deg down, gripper swung
             30 deg back toward the base, gripper rolled 30 deg counter-clockwise seen from above"}
workspace:                   # the URDF's base link is where the arm stands, z up (its DH frame 0 may point
  frame: world                 # z down, as the SO-101's does): nothing of the arm below the table
  floor_z: 0
