# the joint axis (z of Jo) has length 1e-3
name: near_zero_axis
modules:
  j:
    kind: joint
    joint: revolute
    Jo: {matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0.001, 0], [0, 0, 0, 1]]}
    Ju: ""
sequence: [j]
