# A 'true' OpenManipulator-X for calibration tests and demos: configs/openmanipulator_x.yaml with the zero offsets
# 1-2 deg and the link lengths 1-3 mm off, as an arm assembled a little off its datasheet would be.
name: openmanipulator_x_true
description: ROBOTIS OpenManipulator-X, 4-DOF arm (gripper not modelled)
source: >-
  Link lengths from the ROBOTIS e-manual, OpenManipulator-X specification (77, 128, 24, 124, 126 mm);
  joint axes and limits from ROBOTIS' open_manipulator_x_description URDF (shoulder, elbow and wrist about +y,
  so positive values tilt the arm forward and down). Zero pose: upper arm up, forearm and hand forward.
units: {length: mm, angle: deg}
convention: standard
joints:
  - name: waist
    type: revolute
    a: -1.5
    alpha: -90
    d: 79.2
    theta: 1.2
    limits: [-162, 162]
    servo: {id: 11, model: XM430-W350}
  - name: shoulder
    type: revolute
    a: 132.330565        # 2.1 mm longer
    alpha: 0
    d: 1.1
    theta: -81.080345    # 1.7 deg off    # -atan2(128, 24): the upper arm leans 10.6 deg forward of vertical
    limits: [-102.6, 90]
    servo: {id: 12, model: XM430-W350}
  - name: elbow
    type: revolute
    a: 121.4
    alpha: 0
    d: 0
    theta: 80.180345
    limits: [-54, 79.2]
    servo: {id: 13, model: XM430-W350}
  - name: wrist
    type: revolute
    a: 127.4
    alpha: 0
    d: 0
    theta: 1.9
    limits: [-102.6, 117]
    servo: {id: 14, model: XM430-W350}
bus: {port: /dev/ttyUSB0, baudrate: 1000000, protocol: 2}
