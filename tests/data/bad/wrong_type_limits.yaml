name: wrong_type_limits
modules:
  j: {kind: joint, joint: revolute, Jo: "", Ju: "", limits: "-90..90"}
sequence: [j]
