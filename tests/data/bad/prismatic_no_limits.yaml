name: prismatic_no_limits
modules:
  s: {kind: joint, joint: prismatic, Jo: "", Ju: ""}
sequence: [s]
