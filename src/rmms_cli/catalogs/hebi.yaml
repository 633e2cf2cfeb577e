# HEBI Robotics X-, R- and T-series modules for serial arms, as HRDF 1.6.0 names them.
#
# Frames: every transform maps the element's INPUT interface frame to its OUTPUT interface frame
# (the frame the next element is bolted to), as a product of primitives applied left to right:
# "Trans(0, 0, h) Rot(x, 90)" = Tz(h) * Rx(90 deg). z points out of each interface.
#
#   actuator     Tz(h) * Rz(q): the housing is the input, the joint turns about +z at the output face
#                (Jo = Tz(h), Ju = I); every gear variant of a family has the same geometry.
#   bracket      T(0, y, z) * Rx(-90 deg) (Left types) or T(0, y, z) * Rx(+90 deg) (Right types).
#   link         parameters extension (m, along the tube) and twist (deg, about the tube):
#                  <type>_link               RightAngle -> RightAngle  Tz(e) Tx(extension) Rx(twist) Tz(e)
#                  <type>_link_to_inline     RightAngle -> Inline      Tz(e) Tx(extension) Rx(twist) Ry(90)
#                  <type>_link_from_inline   Inline -> RightAngle      Ry(-90) Tx(extension) Rx(twist) Tz(e)
#                  <type>_link_inline        Inline -> Inline          Rz(twist) Tz(extension)
#                e = 0.02 m (X5, R8) or 0.0275 m (R25, R25-R8). R25-R8 (the R25 to R8 adaptor link)
#                has no Inline output in HRDF 1.6.0, so it has only the first and third forms.
#   end effector X5Parallel, R8Parallel: Tz(0.095) (the parallel jaw gripper's end-effector frame).
#                Custom: T(output_trans) * R(output_rot), with the rotation as roll, pitch, yaw
#                (deg, R = Rz(yaw) Ry(pitch) Rx(roll), as in URDF); the identity by default.
#                rmms import-hrdf writes a Custom end effector as the assembly's `tool`.
#
# HEBI actuators turn without a position limit (no `limits`). Masses (kg) are those of HEBI's
# Apache-2.0 hebi_description package; it gives none for R25/T25 actuators, R25 brackets and links,
# and the grippers, which therefore have no `mass` here. See docs/hebi.md.
units: {length: m, angle: deg}
# Interfaces (HEBI's rule, the one HEBI's tools apply to a kit): every element's input and output
# connector has a type, <family>-<face>-<polarity>. The face is AH (an actuator's housing) or AO
# (an actuator's output flange); X5, X8 are family X, R8, T5, T8 family R8, R25, T25 family R25.
# An output mates only with an input of the same family and face and the other polarity: an
# actuator's output takes a bracket, a link or a gripper of its family, and a bracket's or a link's
# output takes an actuator's housing. So an actuator cannot sit on an actuator, nor a bracket on a
# bracket, and the R25-R8 link adapts an R25 output to an R8 actuator. An end effector has no
# output (out: none): nothing follows it. rmms refuses an assembly of this catalog whose
# neighbours do not mate, and rmms hrdf reads and writes kits by these declarations.
# Checked against HEBI's own library: libhebi 2.25 (hebi-py 2.15, import_from_hrdf) loads
# exactly the pairs these rules accept, over all 3136 ordered pairs of the 56 modules below
# (tests/formats/test_interfaces_hebi.py).
mates:
  X-AO-A: [X-AO-B]
  X-AH-B: [X-AH-A]
  R8-AO-A: [R8-AO-B]
  R8-AH-B: [R8-AH-A]
  R25-AO-A: [R25-AO-B]
  R25-AH-B: [R25-AH-A]
modules:
  # X5 actuators (h = 0.03105 m)
  X5-1: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.03105)", Ju: I, mass: 0.315, interfaces: {in: X-AH-A, out: X-AO-A}}
  X5-4: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.03105)", Ju: I, mass: 0.335, interfaces: {in: X-AH-A, out: X-AO-A}}
  X5-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.03105)", Ju: I, mass: 0.36, interfaces: {in: X-AH-A, out: X-AO-A}}
  # X8 actuators (h = 0.0451 m)
  X8-3: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0451)", Ju: I, mass: 0.46, interfaces: {in: X-AH-A, out: X-AO-A}}
  X8-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0451)", Ju: I, mass: 0.48, interfaces: {in: X-AH-A, out: X-AO-A}}
  X8-16: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0451)", Ju: I, mass: 0.5, interfaces: {in: X-AH-A, out: X-AO-A}}
  # R8 actuators (h = 0.051 m)
  R8-3: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.051)", Ju: I, mass: 0.67, interfaces: {in: R8-AH-A, out: R8-AO-A}}
  R8-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.051)", Ju: I, mass: 0.685, interfaces: {in: R8-AH-A, out: R8-AO-A}}
  R8-16: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.051)", Ju: I, mass: 0.715, interfaces: {in: R8-AH-A, out: R8-AO-A}}
  # T5 actuators (h = 0.034 m)
  T5-1: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.034)", Ju: I, mass: 0.45, interfaces: {in: R8-AH-A, out: R8-AO-A}}
  T5-4: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.034)", Ju: I, mass: 0.45, interfaces: {in: R8-AH-A, out: R8-AO-A}}
  T5-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.034)", Ju: I, mass: 0.45, interfaces: {in: R8-AH-A, out: R8-AO-A}}
  # T8 actuators (h = 0.0475 m)
  T8-3: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0475)", Ju: I, mass: 0.575, interfaces: {in: R8-AH-A, out: R8-AO-A}}
  T8-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0475)", Ju: I, mass: 0.575, interfaces: {in: R8-AH-A, out: R8-AO-A}}
  T8-16: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0475)", Ju: I, mass: 0.575, interfaces: {in: R8-AH-A, out: R8-AO-A}}
  # R25 actuators (h = 0.069 m)
  R25-8: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.069)", Ju: I, interfaces: {in: R25-AH-A, out: R25-AO-A}}
  R25-20: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.069)", Ju: I, interfaces: {in: R25-AH-A, out: R25-AO-A}}
  R25-40: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.069)", Ju: I, interfaces: {in: R25-AH-A, out: R25-AO-A}}
  # T25 actuators (h = 0.067 m)
  T25-8: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.067)", Ju: I, interfaces: {in: R25-AH-A, out: R25-AO-A}}
  T25-20: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.067)", Ju: I, interfaces: {in: R25-AH-A, out: R25-AO-A}}
  T25-40: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.067)", Ju: I, interfaces: {in: R25-AH-A, out: R25-AO-A}}
  # X5 brackets
  X5LightLeft: {kind: link, L: "Trans(0, 0.043, 0.04) Rot(x, -90)", mass: 0.1, interfaces: {in: X-AO-B, out: X-AH-B}}
  X5LightRight: {kind: link, L: "Trans(0, -0.043, 0.04) Rot(x, 90)", mass: 0.1, interfaces: {in: X-AO-B, out: X-AH-B}}
  X5HeavyLeftInside: {kind: link, L: "Trans(0, -0.0225, 0.055) Rot(x, -90)", mass: 0.215, interfaces: {in: X-AO-B, out: X-AH-B}}
  X5HeavyLeftOutside: {kind: link, L: "Trans(0, 0.0375, 0.055) Rot(x, -90)", mass: 0.215, interfaces: {in: X-AO-B, out: X-AH-B}}
  X5HeavyRightInside: {kind: link, L: "Trans(0, 0.0225, 0.055) Rot(x, 90)", mass: 0.215, interfaces: {in: X-AO-B, out: X-AH-B}}
  X5HeavyRightOutside: {kind: link, L: "Trans(0, -0.0375, 0.055) Rot(x, 90)", mass: 0.215, interfaces: {in: X-AO-B, out: X-AH-B}}
  # R8 brackets
  R8LightLeft: {kind: link, L: "Trans(0, 0.043, 0.04) Rot(x, -90)", mass: 0.1, interfaces: {in: R8-AO-B, out: R8-AH-B}}
  R8LightRight: {kind: link, L: "Trans(0, -0.043, 0.04) Rot(x, 90)", mass: 0.1, interfaces: {in: R8-AO-B, out: R8-AH-B}}
  R8HeavyLeftInside: {kind: link, L: "Trans(0, -0.0225, 0.055) Rot(x, -90)", mass: 0.215, interfaces: {in: R8-AO-B, out: R8-AH-B}}
  R8HeavyLeftOutside: {kind: link, L: "Trans(0, 0.0375, 0.055) Rot(x, -90)", mass: 0.215, interfaces: {in: R8-AO-B, out: R8-AH-B}}
  R8HeavyRightInside: {kind: link, L: "Trans(0, 0.0225, 0.055) Rot(x, 90)", mass: 0.215, interfaces: {in: R8-AO-B, out: R8-AH-B}}
  R8HeavyRightOutside: {kind: link, L: "Trans(0, -0.0375, 0.055) Rot(x, 90)", mass: 0.215, interfaces: {in: R8-AO-B, out: R8-AH-B}}
  # R25 brackets
  R25LightLeft: {kind: link, L: "Trans(0, 0.055, 0.055) Rot(x, -90)", interfaces: {in: R25-AO-B, out: R25-AH-B}}
  R25LightRight: {kind: link, L: "Trans(0, -0.055, 0.055) Rot(x, 90)", interfaces: {in: R25-AO-B, out: R25-AH-B}}
  R25HeavyLeftInside: {kind: link, L: "Trans(0, -0.035, 0.07) Rot(x, -90)", interfaces: {in: R25-AO-B, out: R25-AH-B}}
  R25HeavyLeftOutside: {kind: link, L: "Trans(0, 0.055, 0.07) Rot(x, -90)", interfaces: {in: R25-AO-B, out: R25-AH-B}}
  R25HeavyRightInside: {kind: link, L: "Trans(0, 0.035, 0.07) Rot(x, 90)", interfaces: {in: R25-AO-B, out: R25-AH-B}}
  R25HeavyRightOutside: {kind: link, L: "Trans(0, -0.055, 0.07) Rot(x, 90)", interfaces: {in: R25-AO-B, out: R25-AH-B}}
  # X5 links (e = 0.02 m)
  X5_link:
    kind: link
    description: "X5 link, RightAngle -> RightAngle"
    interfaces: {in: X-AO-B, out: X-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  X5_link_to_inline:
    kind: link
    description: "X5 link, RightAngle -> Inline"
    interfaces: {in: X-AO-B, out: X-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Rot(y, 90)"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  X5_link_from_inline:
    kind: link
    description: "X5 link, Inline -> RightAngle"
    interfaces: {in: X-AO-B, out: X-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(y, -90) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  X5_link_inline:
    kind: link
    description: "X5 link, Inline -> Inline"
    interfaces: {in: X-AO-B, out: X-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(z, {twist}) Trans(0, 0, {extension})"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  # R8 links (e = 0.02 m)
  R8_link:
    kind: link
    description: "R8 link, RightAngle -> RightAngle"
    interfaces: {in: R8-AO-B, out: R8-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  R8_link_to_inline:
    kind: link
    description: "R8 link, RightAngle -> Inline"
    interfaces: {in: R8-AO-B, out: R8-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Rot(y, 90)"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  R8_link_from_inline:
    kind: link
    description: "R8 link, Inline -> RightAngle"
    interfaces: {in: R8-AO-B, out: R8-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(y, -90) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  R8_link_inline:
    kind: link
    description: "R8 link, Inline -> Inline"
    interfaces: {in: R8-AO-B, out: R8-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(z, {twist}) Trans(0, 0, {extension})"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  # R25 links (e = 0.0275 m)
  R25_link:
    kind: link
    description: "R25 link, RightAngle -> RightAngle"
    interfaces: {in: R25-AO-B, out: R25-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.0275) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.0275)"
  R25_link_to_inline:
    kind: link
    description: "R25 link, RightAngle -> Inline"
    interfaces: {in: R25-AO-B, out: R25-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.0275) Trans({extension}, 0, 0) Rot(x, {twist}) Rot(y, 90)"
  R25_link_from_inline:
    kind: link
    description: "R25 link, Inline -> RightAngle"
    interfaces: {in: R25-AO-B, out: R25-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(y, -90) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.0275)"
  R25_link_inline:
    kind: link
    description: "R25 link, Inline -> Inline"
    interfaces: {in: R25-AO-B, out: R25-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(z, {twist}) Trans(0, 0, {extension})"
  # R25-R8 links (e = 0.0275 m)
  R25-R8_link:
    kind: link
    description: "R25-R8 link, RightAngle -> RightAngle"
    interfaces: {in: R25-AO-B, out: R8-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.0275) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.0275)"
  R25-R8_link_from_inline:
    kind: link
    description: "R25-R8 link, Inline -> RightAngle"
    interfaces: {in: R25-AO-B, out: R8-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(y, -90) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.0275)"
  # end effectors
  X5Parallel: {kind: link, L: "Trans(0, 0, 0.095)", description: "X5 parallel jaw gripper end-effector frame", interfaces: {in: X-AO-B, out: none}}
  R8Parallel: {kind: link, L: "Trans(0, 0, 0.095)", description: "R8 parallel jaw gripper end-effector frame", interfaces: {in: R8-AO-B, out: none}}
  Custom:
    kind: link
    description: "Custom end effector: output_trans (x, y, z) then output_rot (roll, pitch, yaw)"
    interfaces: {out: none}
    params: {x: 0, y: 0, z: 0, roll: 0, pitch: 0, yaw: 0}
    L: "Trans({x}, {y}, {z}) Rot(z, {yaw}) Rot(y, {pitch}) Rot(x, {roll})"
