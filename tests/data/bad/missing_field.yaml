name: missing_field
modules:
  elbow:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.05)"
sequence: [elbow]
