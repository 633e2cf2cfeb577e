name: not_rigid_scale
modules:
  j:
    kind: joint
    joint: revolute
    Jo: {matrix: [[2, 0, 0, 0], [0, 2, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]}
    Ju: ""
sequence: [j]
