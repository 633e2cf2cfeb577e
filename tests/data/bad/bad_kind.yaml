name: bad_kind
modules:
  j: {kind: jiont, joint: revolute, Jo: "", Ju: ""}
sequence: [j]
