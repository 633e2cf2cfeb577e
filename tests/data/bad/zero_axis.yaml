# the joint axis (z of Jo) is the zero vector
name: zero_axis
modules:
  j:
    kind: joint
    joint: revolute
    Jo: {matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1]]}
    Ju: ""
sequence: [j]
