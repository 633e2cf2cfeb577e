name: unknown_module_key
modules:
  j: {kind: joint, joint: revolute, Jo: "", Ju: "", limit: [-90, 90]}
sequence: [j]
