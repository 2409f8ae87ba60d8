# so_arm100: imported by `robokin import-urdf` from so100.urdf, links base -> gripper.
# Joint values are the URDF's (same zero, same sign, same names): theta of a revolute row and d of a
# prismatic one hold the offset that makes 0 the URDF's zero pose. base: is the URDF base link -> DH frame 0,
# tool: the last DH frame -> the tip link; FK equals the URDF's (checked on import to 1e-9 m and rad).
# Servos: Feetech STS3215, ids 1-5 as LeRobot sets them up, 1 Mbps. The URDF's zero pose is at the end of
# shoulder_lift's and elbow_flex's ranges ([0, 200.5] and [-180, 0] deg): their zero ticks (and wrist_flex's) put
# the middle of the range at the centre tick 2048, as LeRobot's calibration does, so every range fits one turn (an
# STS3215 has no multi-turn position mode). wrist_roll's URDF range (±3.14158 rad) is 4095.99 ticks, one more than
# position mode holds: written as ±179.9°.
# The gripper (id 6, STS3215) is not a DH joint: the chain ends at the jaw's frame, so the config has no row or
# servo block for it and the arm's verbs never address id 6 (drive the jaw with `robokin servo PORT 6 …`).
# Zero ticks and directions depend on how the horns were mounted: run `robokin calibrate` first.
name: so100
description: "SO-100 arm (TheRobotStudio SO-ARM100), 5 DOF to the gripper link (the URDF has no tool-centre frame); jaw not modelled"
source:
  file: so100.urdf
  sha256: f7050417ebbb79358f113ddd4bca2b457b2c6d5048193331db5a04a0066439ed
  base: base
  tip: gripper
  repo: TheRobotStudio/SO-ARM100
  commit: fda892cba81032c46c40976a48c9ceadbf40a9ca
  path: Simulation/SO100/so100.urdf
  copy: tests/data/urdf/so100.urdf
  licence: Apache-2.0
units: {length: mm, angle: deg}
convention: standard
base: {xyz: [0, -45.20010439, 0.000285972], rpy: [-0.0003624986, 0, 0]}
tool: {xyz: [0, 0, 0], rpy: [90, 0, -0.0003624986]}
joints:
  - {name: shoulder_pan, type: revolute, a: -30.6, alpha: 90, d: 118.999714029, theta: 90, limits: [-114.5915590262, 114.5915590262], max_velocity: 57.2957795131, servo: {id: 1, model: STS3215}}
  - {name: shoulder_lift, type: revolute, a: 116.000021121, alpha: 0, d: 0, theta: 0.8355569563, limits: [0, 200.5352282958], max_velocity: 57.2957795131, servo: {id: 2, model: STS3215, zero_tick: 907}}
  - {name: elbow_flex, type: revolute, a: -135.000185185, alpha: 0, d: 0, theta: -16.1758141906, limits: [-179.9992750027, 0], max_velocity: 57.2957795131, servo: {id: 3, model: STS3215, zero_tick: 3072}}
  - {name: wrist_flex, type: revolute, a: 0, alpha: -90, d: 0, theta: -55.0882879009, limits: [-143.2394487827, 68.7549354157], max_velocity: 57.2957795131, servo: {id: 4, model: STS3215, zero_tick: 2472}}
  - {name: wrist_roll, type: revolute, a: 0, alpha: 0, d: -60.1, theta: 0, limits: [-179.9, 179.9], max_velocity: 57.2957795131, servo: {id: 5, model: STS3215}}
bus: {baudrate: 1000000}
workspace:                   # the URDF's base link is where the arm stands, z up (its DH frame 0 may point
  frame: world                 # z down, as the SO-101's does): nothing of the arm below the table
  floor_z: 0
