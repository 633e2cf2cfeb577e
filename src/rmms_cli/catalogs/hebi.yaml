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
modules:
  # X5 actuators (h = 0.03105 m)
  X5-1: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.03105)", Ju: I, mass: 0.315}
  X5-4: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.03105)", Ju: I, mass: 0.335}
  X5-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.03105)", Ju: I, mass: 0.36}
  # X8 actuators (h = 0.0451 m)
  X8-3: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0451)", Ju: I, mass: 0.46}
  X8-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0451)", Ju: I, mass: 0.48}
  X8-16: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0451)", Ju: I, mass: 0.5}
  # R8 actuators (h = 0.051 m)
  R8-3: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.051)", Ju: I, mass: 0.67}
  R8-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.051)", Ju: I, mass: 0.685}
  R8-16: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.051)", Ju: I, mass: 0.715}
  # T5 actuators (h = 0.034 m)
  T5-1: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.034)", Ju: I, mass: 0.45}
  T5-4: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.034)", Ju: I, mass: 0.45}
  T5-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.034)", Ju: I, mass: 0.45}
  # T8 actuators (h = 0.0475 m)
  T8-3: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0475)", Ju: I, mass: 0.575}
  T8-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0475)", Ju: I, mass: 0.575}
  T8-16: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0475)", Ju: I, mass: 0.575}
  # R25 actuators (h = 0.069 m)
  R25-8: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.069)", Ju: I}
  R25-20: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.069)", Ju: I}
  R25-40: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.069)", Ju: I}
  # T25 actuators (h = 0.067 m)
  T25-8: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.067)", Ju: I}
  T25-20: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.067)", Ju: I}
  T25-40: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.067)", Ju: I}
  # X5 brackets
  X5LightLeft: {kind: link, L: "Trans(0, 0.043, 0.04) Rot(x, -90)", mass: 0.1}
  X5LightRight: {kind: link, L: "Trans(0, -0.043, 0.04) Rot(x, 90)", mass: 0.1}
  X5HeavyLeftInside: {kind: link, L: "Trans(0, -0.0225, 0.055) Rot(x, -90)", mass: 0.215}
  X5HeavyLeftOutside: {kind: link, L: "Trans(0, 0.0375, 0.055) Rot(x, -90)", mass: 0.215}
  X5HeavyRightInside: {kind: link, L: "Trans(0, 0.0225, 0.055) Rot(x, 90)", mass: 0.215}
  X5HeavyRightOutside: {kind: link, L: "Trans(0, -0.0375, 0.055) Rot(x, 90)", mass: 0.215}
  # R8 brackets
  R8LightLeft: {kind: link, L: "Trans(0, 0.043, 0.04) Rot(x, -90)", mass: 0.1}
  R8LightRight: {kind: link, L: "Trans(0, -0.043, 0.04) Rot(x, 90)", mass: 0.1}
  R8HeavyLeftInside: {kind: link, L: "Trans(0, -0.0225, 0.055) Rot(x, -90)", mass: 0.215}
  R8HeavyLeftOutside: {kind: link, L: "Trans(0, 0.0375, 0.055) Rot(x, -90)", mass: 0.215}
  R8HeavyRightInside: {kind: link, L: "Trans(0, 0.0225, 0.055) Rot(x, 90)", mass: 0.215}
  R8HeavyRightOutside: {kind: link, L: "Trans(0, -0.0375, 0.055) Rot(x, 90)", mass: 0.215}
  # R25 brackets
  R25LightLeft: {kind: link, L: "Trans(0, 0.055, 0.055) Rot(x, -90)"}
  R25LightRight: {kind: link, L: "Trans(0, -0.055, 0.055) Rot(x, 90)"}
  R25HeavyLeftInside: {kind: link, L: "Trans(0, -0.035, 0.07) Rot(x, -90)"}
  R25HeavyLeftOutside: {kind: link, L: "Trans(0, 0.055, 0.07) Rot(x, -90)"}
  R25HeavyRightInside: {kind: link, L: "Trans(0, 0.035, 0.07) Rot(x, 90)"}
  R25HeavyRightOutside: {kind: link, L: "Trans(0, -0.055, 0.07) Rot(x, 90)"}
  # X5 links (e = 0.02 m)
  X5_link:
    kind: link
    description: "X5 link, RightAngle -> RightAngle"
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  X5_link_to_inline:
    kind: link
    description: "X5 link, RightAngle -> Inline"
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Rot(y, 90)"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  X5_link_from_inline:
    kind: link
    description: "X5 link, Inline -> RightAngle"
    params: {extension: 0.325, twist: 0}
    L: "Rot(y, -90) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  X5_link_inline:
    kind: link
    description: "X5 link, Inline -> Inline"
    params: {extension: 0.325, twist: 0}
    L: "Rot(z, {twist}) Trans(0, 0, {extension})"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  # R8 links (e = 0.02 m)
  R8_link:
    kind: link
    description: "R8 link, RightAngle -> RightAngle"
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  R8_link_to_inline:
    kind: link
    description: "R8 link, RightAngle -> Inline"
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Rot(y, 90)"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  R8_link_from_inline:
    kind: link
    description: "R8 link, Inline -> RightAngle"
    params: {extension: 0.325, twist: 0}
    L: "Rot(y, -90) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  R8_link_inline:
    kind: link
    description: "R8 link, Inline -> Inline"
    params: {extension: 0.325, twist: 0}
    L: "Rot(z, {twist}) Trans(0, 0, {extension})"
    mass: "0.4 * ({extension} + 0.03) + 0.26"
  # R25 links (e = 0.0275 m)
  R25_link:
    kind: link
    description: "R25 link, RightAngle -> RightAngle"
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.0275) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.0275)"
  R25_link_to_inline:
    kind: link
    description: "R25 link, RightAngle -> Inline"
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.0275) Trans({extension}, 0, 0) Rot(x, {twist}) Rot(y, 90)"
  R25_link_from_inline:
    kind: link
    description: "R25 link, Inline -> RightAngle"
    params: {extension: 0.325, twist: 0}
    L: "Rot(y, -90) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.0275)"
  R25_link_inline:
    kind: link
    description: "R25 link, Inline -> Inline"
    params: {extension: 0.325, twist: 0}
    L: "Rot(z, {twist}) Trans(0, 0, {extension})"
  # R25-R8 links (e = 0.0275 m)
  R25-R8_link:
    kind: link
    description: "R25-R8 link, RightAngle -> RightAngle"
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.0275) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.0275)"
  R25-R8_link_from_inline:
    kind: link
    description: "R25-R8 link, Inline -> RightAngle"
    params: {extension: 0.325, twist: 0}
    L: "Rot(y, -90) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.0275)"
  # end effectors
  X5Parallel: {kind: link, L: "Trans(0, 0, 0.095)", description: "X5 parallel jaw gripper end-effector frame"}
  R8Parallel: {kind: link, L: "Trans(0, 0, 0.095)", description: "R8 parallel jaw gripper end-effector frame"}
  Custom:
    kind: link
    description: "Custom end effector: output_trans (x, y, z) then output_rot (roll, pitch, yaw)"
    params: {x: 0, y: 0, z: 0, roll: 0, pitch: 0, yaw: 0}
    L: "Trans({x}, {y}, {z}) Rot(z, {yaw}) Rot(y, {pitch}) Rot(x, {roll})"
