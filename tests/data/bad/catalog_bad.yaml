units: {length: m, angle: deg}
modules:
  good: {kind: joint, joint: revolute, Jo: "", Ju: ""}
  broken: {kind: link, L: "Trans(0, 0, 0.1) Rot(x)"}
