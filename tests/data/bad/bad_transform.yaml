name: bad_transform
modules:
  j:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.05) Rot(w, 90)"
    Ju: ""
sequence: [j]
