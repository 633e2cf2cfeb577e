name: bad_joint_type
modules:
  j: {kind: joint, joint: rotary, Jo: "", Ju: ""}
sequence: [j]
