# Unimation Puma 560, standard DH per Corke (Robotics Toolbox), shoulder 26.45 in above the mounting surface.
# Written by benchmarks/make_arms.py from Robotics Toolbox 1.5.0 (rtb.models.DH.Puma560); do not edit by hand.
# One joint module per standard DH row; lengths in m, angles in rad.
name: puma560
units: {length: m, angle: rad}
modules:
  j1:
    kind: joint
    joint: revolute
    Jo: "I"
    Ju: "Trans(0, 0, 0.6718299999999999) Rot(x, 1.5707963267948966)"
    limits: [-2.792526803190927, 2.792526803190927]
  j2:
    kind: joint
    joint: revolute
    Jo: "I"
    Ju: "Trans(0.4318, 0, 0)"
    limits: [-0.7853981633974483, 3.9269908169872414]
  j3:
    kind: joint
    joint: revolute
    Jo: "I"
    Ju: "Trans(0, 0, 0.15005) Trans(0.0203, 0, 0) Rot(x, -1.5707963267948966)"
    limits: [-3.9269908169872414, 0.7853981633974483]
  j4:
    kind: joint
    joint: revolute
    Jo: "I"
    Ju: "Trans(0, 0, 0.4318) Rot(x, 1.5707963267948966)"
    limits: [-1.9198621771937625, 2.9670597283903604]
  j5:
    kind: joint
    joint: revolute
    Jo: "I"
    Ju: "Rot(x, -1.5707963267948966)"
    limits: [-1.7453292519943295, 1.7453292519943295]
  j6:
    kind: joint
    joint: revolute
    Jo: "I"
    Ju: "I"
    limits: [-4.642575810304916, 4.642575810304916]
sequence: [j1, j2, j3, j4, j5, j6]
base: "I"
tool: "I"
