# open_manipulator_x: imported by `robokin import-urdf` from open_manipulator_x.urdf, links world -> end_effector_link.
# Joint values are the URDF's (same zero, same sign, same names): theta of a revolute row and d of a
# prismatic one hold the offset that makes 0 the URDF's zero pose. base: is the URDF base link -> DH frame 0,
# tool: the last DH frame -> the tip link; FK equals the URDF's (checked on import to 1e-9 m and rad).
# Fixed joints folded into the rows: world_fixed, end_effector_joint.
# max_velocity is left to the servos, as in configs/openmanipulator_x.yaml: the URDF's 4.8 rad/s (275 deg/s) is
# above the XM430-W350's Velocity Limit (274.8 deg/s), which `move` refuses.
# configs/openmanipulator_x.yaml is the hand-written table of the same arm: same link lengths, zeros and signs; its
# world is 12 mm in front of and 17.5 mm below this one's, its tool frame a quarter turn about x from
# end_effector_link (tests/test_urdf.py checks both).
name: openmanipulator_x_urdf
description: "ROBOTIS OpenManipulator-X from its URDF (branch feature-urdf), 4 DOF to end_effector_link; gripper not modelled"
source:
  file: open_manipulator_x.urdf
  sha256: "784078c2a5bb16accd2ca4cbcf0d340403d6d343f047b433b503aeae85ef17d3"
  base: world
  tip: end_effector_link
  repo: ROBOTIS-GIT/open_manipulator
  commit: "7d7e81b0d3da98f10346e39d7d090099bcec2af6"
  path: open_manipulator_description/urdf/open_manipulator_x/open_manipulator_x.urdf
  copy: tests/data/urdf/open_manipulator_x.urdf
  licence: Apache-2.0
units: {length: mm, angle: deg}
convention: standard
base: {xyz: [12, 0, 0], rpy: [0, 0, 0]}
tool: {xyz: [0, 0, 0], rpy: [90, 0, 0]}
joints:
  - {name: joint1, type: revolute, a: 0, alpha: -90, d: 59.5, theta: 0, limits: [-180, 180], servo: {id: 11, model: XM430-W350}}
  - {name: joint2, type: revolute, a: 130.230564769, alpha: 0, d: 0, theta: -79.3803447238, limits: [-85.9436692696, 85.9436692696], servo: {id: 12, model: XM430-W350}}
  - {name: joint3, type: revolute, a: 124, alpha: 0, d: 0, theta: 79.3803447238, limits: [-85.9436692696, 80.2140913183], servo: {id: 13, model: XM430-W350}}
  - {name: joint4, type: revolute, a: 126, alpha: 0, d: 0, theta: 0, limits: [-97.4028251722, 112.8726856408], servo: {id: 14, model: XM430-W350}}
bus: {port: "/dev/ttyUSB0", baudrate: 1000000, protocol: 2}
calibration:                 # the poses 'robokin calibrate' asks for, joints in config units (deg)
  # file: omx_calibration.yaml     # add once 'robokin calibrate ... --calibration FILE' has written it
  poses:
    - {name: home, joints: [0, 0, 0, 0],
       say: "upper arm straight up, forearm and hand level, pointing forward"}
    - {name: reach, joints: [30, 30, -30, 30],
       say: "turned 30 deg left, upper arm leaning 30 deg forward, forearm raised 30 deg, hand tipped 30 deg down"}
workspace:                   # the URDF's base link is where the arm stands, z up (its DH frame 0 may point
  frame: world                 # z down, as the SO-101's does): nothing of the arm below the table
  floor_z: 0
