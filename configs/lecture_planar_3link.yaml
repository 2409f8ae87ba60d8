# The lecture's planar three-link arm (Kolb, "Mehrgliedrige Modelle", section 9.1.4, Newton example).
name: lecture_planar_3link
description: Planar 3R chain of the lecture's numerical-IK example (lengths 150, 200, 100; base at (50, 400))
source: ../shared/seed/kinematics-lecture-de.txt, section 9.1.4 (P1 = (50, 400), l = (150, 200, 100))
units: {length: mm, angle: rad}
convention: standard
base: {xyz: [50, 400, 0]}
joints:
  - {name: phi1, type: revolute, a: 150, alpha: 0, d: 0, theta: 0, limits: [-2*pi, 2*pi]}
  - {name: phi2, type: revolute, a: 200, alpha: 0, d: 0, theta: 0, limits: [-2*pi, 2*pi]}
  - {name: phi3, type: revolute, a: 100, alpha: 0, d: 0, theta: 0, limits: [-2*pi, 2*pi]}
