# Franka Emika Panda, modified (Craig) DH as in Franka's documentation; tool = the toolbox's hand offset.
# Written by benchmarks/make_arms.py from Robotics Toolbox 1.5.0 (rtb.models.DH.Panda); do not edit by hand.
# One joint module per modified DH row; lengths in m, angles in rad.
name: panda
units: {length: m, angle: rad}
modules:
  j1:
    kind: joint
    joint: revolute
    Jo: "I"
    Ju: "Trans(0, 0, 0.333)"
    limits: [-2.8973, 2.8973]
  j2:
    kind: joint
    joint: revolute
    Jo: "Rot(x, -1.5707963267948966)"
    Ju: "I"
    limits: [-1.7628, 1.7628]
  j3:
    kind: joint
    joint: revolute
    Jo: "Rot(x, 1.5707963267948966)"
    Ju: "Trans(0, 0, 0.316)"
    limits: [-2.8973, 2.8973]
  j4:
    kind: joint
    joint: revolute
    Jo: "Rot(x, 1.5707963267948966) Trans(0.0825, 0, 0)"
    Ju: "I"
    limits: [-3.0718, -0.0698]
  j5:
    kind: joint
    joint: revolute
    Jo: "Rot(x, -1.5707963267948966) Trans(-0.0825, 0, 0)"
    Ju: "Trans(0, 0, 0.384)"
    limits: [-2.8973, 2.8973]
  j6:
    kind: joint
    joint: revolute
    Jo: "Rot(x, 1.5707963267948966)"
    Ju: "I"
    limits: [-0.0175, 3.7525]
  j7:
    kind: joint
    joint: revolute
    Jo: "Rot(x, 1.5707963267948966) Trans(0.088, 0, 0)"
    Ju: "Trans(0, 0, 0.107)"
    limits: [-2.8973, 2.8973]
sequence: [j1, j2, j3, j4, j5, j6, j7]
base: "I"
tool: "Trans(0, 0, 0.10300000000000001) Rot(z, -0.7853981633974483)"
