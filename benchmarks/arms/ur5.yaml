# Universal Robots UR5, standard DH. d1 = 0.089159 m as published by Universal Robots (Robotics Toolbox 1.5.0 has 0.089459); limits are the toolbox's default qlim of +-pi.
# Written by benchmarks/make_arms.py from Robotics Toolbox 1.5.0 (rtb.models.DH.UR5); do not edit by hand.
# One joint module per standard DH row; lengths in m, angles in rad.
name: ur5
units: {length: m, angle: rad}
modules:
  j1:
    kind: joint
    joint: revolute
    Jo: "I"
    Ju: "Trans(0, 0, 0.089159) Rot(x, 1.5707963267948966)"
    limits: [-3.141592653589793, 3.141592653589793]
  j2:
    kind: joint
    joint: revolute
    Jo: "I"
    Ju: "Trans(-0.425, 0, 0)"
    limits: [-3.141592653589793, 3.141592653589793]
  j3:
    kind: joint
    joint: revolute
    Jo: "I"
    Ju: "Trans(-0.39225, 0, 0)"
    limits: [-3.141592653589793, 3.141592653589793]
  j4:
    kind: joint
    joint: revolute
    Jo: "I"
    Ju: "Trans(0, 0, 0.10915) Rot(x, 1.5707963267948966)"
    limits: [-3.141592653589793, 3.141592653589793]
  j5:
    kind: joint
    joint: revolute
    Jo: "I"
    Ju: "Trans(0, 0, 0.09465) Rot(x, -1.5707963267948966)"
    limits: [-3.141592653589793, 3.141592653589793]
  j6:
    kind: joint
    joint: revolute
    Jo: "I"
    Ju: "Trans(0, 0, 0.0823)"
    limits: [-3.141592653589793, 3.141592653589793]
sequence: [j1, j2, j3, j4, j5, j6]
base: "I"
tool: "I"
