# so101_new_calib: imported by `robokin import-urdf` from so101_new_calib.urdf, links base_link -> gripper_frame_link.
# Joint values are the URDF's (same zero, same sign, same names): theta of a revolute row and d of a
# prismatic one hold the offset that makes 0 the URDF's zero pose. base: is the URDF base link -> DH frame 0,
# tool: the last DH frame -> the tip link; FK equals the URDF's (checked on import to 1e-9 m and rad).
# Fixed joints folded into the rows: gripper_frame_joint.
# The leader is the follower's arm with a handle: same links, same joint names and limits, ids 1-5 (the handle's
# trigger is id 6). Its servos are STS3215 with other gear ratios inside (the kit's 1/147, 1/191 and 1/345
# versions); the encoder reads the output shaft, so on the bus they are STS3215s (model number 777, 4096 ticks a
# turn) and the config names them so. Its torque stays off: it is a joint-angle sensor (`robokin follow`).
# The trigger (id 6) is not a DH joint: the chain ends at the jaw's frame, so the config has no row or servo block
# for it and the arm's verbs never address id 6 (drive the jaw with `robokin servo PORT 6 …`).
# Zero ticks and directions depend on how the horns were mounted: run `robokin calibrate` first.
name: so101_leader
description: "SO-101 leader arm (TheRobotStudio SO-ARM100): the follower's kinematics, moved by hand; handle not modelled"
source:
  file: so101_new_calib.urdf
  sha256: "3a65d2d35e68a8d2f0c2cc176d19b884506543c93ba72980145b80abe276022c"
  base: base_link
  tip: gripper_frame_link
  repo: TheRobotStudio/SO-ARM100
  commit: fda892cba81032c46c40976a48c9ceadbf40a9ca
  path: Simulation/SO101/so101_new_calib.urdf
  copy: tests/data/urdf/so101_new_calib.urdf
  licence: Apache-2.0
units: {length: mm, angle: deg}
convention: standard
base: {xyz: [38.8353, 0.000156607, 0], rpy: [-179.9998479605, 4e-10, 0]}
tool: {xyz: [0, 0, 0], rpy: [-180, 0.0001520395, 178.4184508261]}
joints:
  - {name: shoulder_pan, type: revolute, a: 30.399132862, alpha: 89.9999999992, d: -116.6, theta: -0.0003624986, limits: [-109.999875256, 109.999875256], max_velocity: 180, servo: {id: 1, model: STS3215}}
  - {name: shoulder_lift, type: revolute, a: 116.000021121, alpha: 0, d: 0, theta: -76.0322503793, limits: [-100.0000428576, 100.0000428576], max_velocity: 180, servo: {id: 2, model: STS3215}}
  - {name: elbow_flex, type: revolute, a: 135.000185185, alpha: 0, d: 0, theta: 73.8247587672, limits: [-96.8298673771, 96.8298673771], max_velocity: 180, servo: {id: 3, model: STS3215}}
  - {name: wrist_flex, type: revolute, a: -0.000173055, alpha: 90.0002102098, d: -0.178135829, theta: -87.7928811275, limits: [-94.9998401795, 94.9998401795], max_velocity: 180, servo: {id: 4, model: STS3215}}
  - {name: wrist_roll, type: revolute, a: -7.903010614, alpha: 0, d: -159.2274, theta: -1.2075807249, limits: [-157.211024617, 162.7893417104], max_velocity: 180, servo: {id: 5, model: STS3215}}
bus: {baudrate: 1000000}
workspace:                   # the URDF's base link is where the arm stands, z up (its DH frame 0 may point
  frame: world                 # z down, as the SO-101's does): nothing of the arm below the table
  floor_z: 0
