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
# HEBI actuators turn without a position limit (no `limits`).
#
# Physics (issue 22): the figures HEBI's own software uses. Every element has a body, all in SI
# except `velocity` (deg/s, this file's angle unit); `com` is in the element's input frame.
#   mass, com   HEBI's element library, libhebi 2.25 as hebi-py 2.15.0 ships it: for each element,
#               RobotModel.masses and the CoM frame of get_forward_kinematics("com") of a one-element
#               model (import_from_hrdf_string). The library holds them as float32 (0.1 kg reads
#               0.10000000149); here are the decimals they round. Every CoM frame is parallel to the
#               element's input frame. A link's mass is linear in its extension and its CoM is the
#               middle of the tube, for extensions 0 to 2 m and any twist (to 4e-16 kg, 0 m).
#               Actuator bodies ride on the housing (the input side of the joint), as in HEBI's model.
#   effort      N*m, RobotModel.max_efforts (libhebi 2.25).
#   velocity    RobotModel.max_speeds (rad/s) in deg/s: whole numbers (X5-1 9.42478 rad/s = 540 deg/s).
#   inertia     [ixx, iyy, izz, ixy, ixz, iyz] kg*m^2 about the CoM, for the X5, X8 and R8 actuators
#               only: HEBI's Apache-2.0 hebi_description, urdf/components/actuator.xacro (github.com/
#               HebiRobotics/hebi_description, commit 32bafe5b). HEBI's library uses no inertia for
#               gravity, and hebi_description's brackets, links and grippers are rough spheres and
#               rods ("could be improved"), so the other modules are point masses at their CoM.
#   Custom      mass 0: HEBI's Custom end effector has no body unless the kit gives one.
# hebi_description's own actuator figures differ in places: X8/R8 efforts 7/20/38 N*m (library
# 8/23/44) and velocities 8.796/3.142/1.571 rad/s, R8 CoM (-0.02396, -0.00161, 0.02557) m, link
# mass 0.4 (extension + 0.03) + 0.26 kg. Checked: rmms's gravity torques agree with hebi-py's
# get_grav_comp_efforts on every shipped HEBI arm within 1e-6 N*m (tests/formats/test_hebi_oracle.py).
# See docs/hebi.md.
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
  X5-1: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.03105)", Ju: I, interfaces: {in: X-AH-A, out: X-AO-A}, mass: 0.315, com: [-0.0142, -0.0031, 0.0165], inertia: [0.00015, 0.000255, 0.00035, 3.41e-05, 1.18e-05, 2.29e-06], effort: 2.5, velocity: 540}
  X5-4: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.03105)", Ju: I, interfaces: {in: X-AH-A, out: X-AO-A}, mass: 0.335, com: [-0.0142, -0.0031, 0.0165], inertia: [0.00015, 0.000255, 0.00035, 3.41e-05, 1.18e-05, 2.29e-06], effort: 7, velocity: 192}
  X5-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.03105)", Ju: I, interfaces: {in: X-AH-A, out: X-AO-A}, mass: 0.36, com: [-0.0142, -0.0031, 0.0165], inertia: [0.00015, 0.000255, 0.00035, 3.41e-05, 1.18e-05, 2.29e-06], effort: 13, velocity: 84}
  # X8 actuators (h = 0.0451 m)
  X8-3: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0451)", Ju: I, interfaces: {in: X-AH-A, out: X-AO-A}, mass: 0.46, com: [-0.0145, -0.0031, 0.0242], inertia: [0.000246, 0.00038, 0.000463, 4.44e-05, 2.66e-05, 4.22e-06], effort: 8, velocity: 660}
  X8-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0451)", Ju: I, interfaces: {in: X-AH-A, out: X-AO-A}, mass: 0.48, com: [-0.0145, -0.0031, 0.0242], inertia: [0.000246, 0.00038, 0.000463, 4.44e-05, 2.66e-05, 4.22e-06], effort: 23, velocity: 234}
  X8-16: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0451)", Ju: I, interfaces: {in: X-AH-A, out: X-AO-A}, mass: 0.5, com: [-0.0145, -0.0031, 0.0242], inertia: [0.000246, 0.00038, 0.000463, 4.44e-05, 2.66e-05, 4.22e-06], effort: 44, velocity: 120}
  # R8 actuators (h = 0.051 m)
  R8-3: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.051)", Ju: I, interfaces: {in: R8-AH-A, out: R8-AO-A}, mass: 0.67, com: [-0.024, -0.00161, 0.0256], inertia: [0.000488, 0.001009, 0.001186, 1.297e-05, 5.78e-05, 4.94e-06], effort: 8, velocity: 660}
  R8-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.051)", Ju: I, interfaces: {in: R8-AH-A, out: R8-AO-A}, mass: 0.685, com: [-0.024, -0.00161, 0.0256], inertia: [0.000488, 0.001009, 0.001186, 1.297e-05, 5.78e-05, 4.94e-06], effort: 23, velocity: 234}
  R8-16: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.051)", Ju: I, interfaces: {in: R8-AH-A, out: R8-AO-A}, mass: 0.715, com: [-0.024, -0.00161, 0.0256], inertia: [0.000488, 0.001009, 0.001186, 1.297e-05, 5.78e-05, 4.94e-06], effort: 44, velocity: 120}
  # T5 actuators (h = 0.034 m)
  T5-1: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.034)", Ju: I, interfaces: {in: R8-AH-A, out: R8-AO-A}, mass: 0.45, com: [-0.024, -0.00161, 0.0165], effort: 2.5, velocity: 540}
  T5-4: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.034)", Ju: I, interfaces: {in: R8-AH-A, out: R8-AO-A}, mass: 0.45, com: [-0.024, -0.00161, 0.0165], effort: 7, velocity: 192}
  T5-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.034)", Ju: I, interfaces: {in: R8-AH-A, out: R8-AO-A}, mass: 0.45, com: [-0.024, -0.00161, 0.0165], effort: 13, velocity: 84}
  # T8 actuators (h = 0.0475 m)
  T8-3: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0475)", Ju: I, interfaces: {in: R8-AH-A, out: R8-AO-A}, mass: 0.65, com: [-0.024, -0.00161, 0.0256], effort: 8, velocity: 660}
  T8-9: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0475)", Ju: I, interfaces: {in: R8-AH-A, out: R8-AO-A}, mass: 0.65, com: [-0.024, -0.00161, 0.0256], effort: 23, velocity: 234}
  T8-16: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.0475)", Ju: I, interfaces: {in: R8-AH-A, out: R8-AO-A}, mass: 0.65, com: [-0.024, -0.00161, 0.0256], effort: 44, velocity: 120}
  # R25 actuators (h = 0.069 m)
  R25-8: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.069)", Ju: I, interfaces: {in: R25-AH-A, out: R25-AO-A}, mass: 1.9, com: [-0.0268, -0.000357, 0.0349], effort: 16, velocity: 708}
  R25-20: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.069)", Ju: I, interfaces: {in: R25-AH-A, out: R25-AO-A}, mass: 1.9, com: [-0.0268, -0.000357, 0.0349], effort: 40, velocity: 282}
  R25-40: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.069)", Ju: I, interfaces: {in: R25-AH-A, out: R25-AO-A}, mass: 1.9, com: [-0.0268, -0.000357, 0.0349], effort: 80, velocity: 138}
  # T25 actuators (h = 0.067 m)
  T25-8: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.067)", Ju: I, interfaces: {in: R25-AH-A, out: R25-AO-A}, mass: 1.5, com: [-0.0241, -0.0001, 0.0338], effort: 16, velocity: 708}
  T25-20: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.067)", Ju: I, interfaces: {in: R25-AH-A, out: R25-AO-A}, mass: 1.5, com: [-0.0241, -0.0001, 0.0338], effort: 40, velocity: 282}
  T25-40: {kind: joint, joint: revolute, Jo: "Trans(0, 0, 0.067)", Ju: I, interfaces: {in: R25-AH-A, out: R25-AO-A}, mass: 1.5, com: [-0.0241, -0.0001, 0.0338], effort: 80, velocity: 138}
  # X5 brackets
  X5LightLeft: {kind: link, L: "Trans(0, 0.043, 0.04) Rot(x, -90)", interfaces: {in: X-AO-B, out: X-AH-B}, mass: 0.1, com: [0, 0.0215, 0.02]}
  X5LightRight: {kind: link, L: "Trans(0, -0.043, 0.04) Rot(x, 90)", interfaces: {in: X-AO-B, out: X-AH-B}, mass: 0.1, com: [0, -0.0215, 0.02]}
  X5HeavyLeftInside: {kind: link, L: "Trans(0, -0.0225, 0.055) Rot(x, -90)", interfaces: {in: X-AO-B, out: X-AH-B}, mass: 0.215, com: [0, -0.02, 0.0275]}
  X5HeavyLeftOutside: {kind: link, L: "Trans(0, 0.0375, 0.055) Rot(x, -90)", interfaces: {in: X-AO-B, out: X-AH-B}, mass: 0.215, com: [0, 0.02, 0.0275]}
  X5HeavyRightInside: {kind: link, L: "Trans(0, 0.0225, 0.055) Rot(x, 90)", interfaces: {in: X-AO-B, out: X-AH-B}, mass: 0.215, com: [0, 0.02, 0.0275]}
  X5HeavyRightOutside: {kind: link, L: "Trans(0, -0.0375, 0.055) Rot(x, 90)", interfaces: {in: X-AO-B, out: X-AH-B}, mass: 0.215, com: [0, -0.02, 0.0275]}
  # R8 brackets
  R8LightLeft: {kind: link, L: "Trans(0, 0.043, 0.04) Rot(x, -90)", interfaces: {in: R8-AO-B, out: R8-AH-B}, mass: 0.14, com: [0, 0.023, 0.02]}
  R8LightRight: {kind: link, L: "Trans(0, -0.043, 0.04) Rot(x, 90)", interfaces: {in: R8-AO-B, out: R8-AH-B}, mass: 0.14, com: [0, -0.023, 0.02]}
  R8HeavyLeftInside: {kind: link, L: "Trans(0, -0.0225, 0.055) Rot(x, -90)", interfaces: {in: R8-AO-B, out: R8-AH-B}, mass: 0.212, com: [0, -0.02, 0.025]}
  R8HeavyLeftOutside: {kind: link, L: "Trans(0, 0.0375, 0.055) Rot(x, -90)", interfaces: {in: R8-AO-B, out: R8-AH-B}, mass: 0.212, com: [0, 0.02, 0.025]}
  R8HeavyRightInside: {kind: link, L: "Trans(0, 0.0225, 0.055) Rot(x, 90)", interfaces: {in: R8-AO-B, out: R8-AH-B}, mass: 0.212, com: [0, 0.02, 0.025]}
  R8HeavyRightOutside: {kind: link, L: "Trans(0, -0.0375, 0.055) Rot(x, 90)", interfaces: {in: R8-AO-B, out: R8-AH-B}, mass: 0.212, com: [0, -0.02, 0.025]}
  # R25 brackets
  R25LightLeft: {kind: link, L: "Trans(0, 0.055, 0.055) Rot(x, -90)", interfaces: {in: R25-AO-B, out: R25-AH-B}, mass: 0.264, com: [0, 0.0275, 0.0275]}
  R25LightRight: {kind: link, L: "Trans(0, -0.055, 0.055) Rot(x, 90)", interfaces: {in: R25-AO-B, out: R25-AH-B}, mass: 0.264, com: [0, -0.0275, 0.0275]}
  R25HeavyLeftInside: {kind: link, L: "Trans(0, -0.035, 0.07) Rot(x, -90)", interfaces: {in: R25-AO-B, out: R25-AH-B}, mass: 0.472, com: [0, -0.03, 0.035]}
  R25HeavyLeftOutside: {kind: link, L: "Trans(0, 0.055, 0.07) Rot(x, -90)", interfaces: {in: R25-AO-B, out: R25-AH-B}, mass: 0.472, com: [0, 0.045, 0.035]}
  R25HeavyRightInside: {kind: link, L: "Trans(0, 0.035, 0.07) Rot(x, 90)", interfaces: {in: R25-AO-B, out: R25-AH-B}, mass: 0.472, com: [0, 0.03, 0.035]}
  R25HeavyRightOutside: {kind: link, L: "Trans(0, -0.055, 0.07) Rot(x, 90)", interfaces: {in: R25-AO-B, out: R25-AH-B}, mass: 0.472, com: [0, -0.045, 0.035]}
  # X5 links (e = 0.02 m)
  X5_link:
    kind: link
    description: "X5 link, RightAngle -> RightAngle"
    interfaces: {in: X-AO-B, out: X-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)"
    mass: "0.4 * {extension} + 0.199"
    com: ["{extension} / 2", 0, 0.02]
  X5_link_to_inline:
    kind: link
    description: "X5 link, RightAngle -> Inline"
    interfaces: {in: X-AO-B, out: X-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Rot(y, 90)"
    mass: "0.4 * {extension} + 0.212"
    com: ["{extension} / 2", 0, 0.02]
  X5_link_from_inline:
    kind: link
    description: "X5 link, Inline -> RightAngle"
    interfaces: {in: X-AO-B, out: X-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(y, -90) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)"
    mass: "0.4 * {extension} + 0.214"
    com: [0, 0, "{extension} / 2"]
  X5_link_inline:
    kind: link
    description: "X5 link, Inline -> Inline"
    interfaces: {in: X-AO-B, out: X-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(z, {twist}) Trans(0, 0, {extension})"
    mass: "0.4 * {extension} + 0.227"
    com: [0, 0, "{extension} / 2"]
  # R8 links (e = 0.02 m)
  R8_link:
    kind: link
    description: "R8 link, RightAngle -> RightAngle"
    interfaces: {in: R8-AO-B, out: R8-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)"
    mass: "0.4 * {extension} + 0.199"
    com: ["{extension} / 2", 0, 0.02]
  R8_link_to_inline:
    kind: link
    description: "R8 link, RightAngle -> Inline"
    interfaces: {in: R8-AO-B, out: R8-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.02) Trans({extension}, 0, 0) Rot(x, {twist}) Rot(y, 90)"
    mass: "0.4 * {extension} + 0.212"
    com: ["{extension} / 2", 0, 0.02]
  R8_link_from_inline:
    kind: link
    description: "R8 link, Inline -> RightAngle"
    interfaces: {in: R8-AO-B, out: R8-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(y, -90) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.02)"
    mass: "0.4 * {extension} + 0.214"
    com: [0, 0, "{extension} / 2"]
  R8_link_inline:
    kind: link
    description: "R8 link, Inline -> Inline"
    interfaces: {in: R8-AO-B, out: R8-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(z, {twist}) Trans(0, 0, {extension})"
    mass: "0.4 * {extension} + 0.227"
    com: [0, 0, "{extension} / 2"]
  # R25 links (e = 0.0275 m)
  R25_link:
    kind: link
    description: "R25 link, RightAngle -> RightAngle"
    interfaces: {in: R25-AO-B, out: R25-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.0275) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.0275)"
    mass: "0.56 * {extension} + 0.525"
    com: ["{extension} / 2", 0, 0.0275]
  R25_link_to_inline:
    kind: link
    description: "R25 link, RightAngle -> Inline"
    interfaces: {in: R25-AO-B, out: R25-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.0275) Trans({extension}, 0, 0) Rot(x, {twist}) Rot(y, 90)"
    mass: "0.56 * {extension} + 0.637"
    com: ["{extension} / 2", 0, 0.0275]
  R25_link_from_inline:
    kind: link
    description: "R25 link, Inline -> RightAngle"
    interfaces: {in: R25-AO-B, out: R25-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(y, -90) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.0275)"
    mass: "0.56 * {extension} + 0.526"
    com: [0, 0, "{extension} / 2"]
  R25_link_inline:
    kind: link
    description: "R25 link, Inline -> Inline"
    interfaces: {in: R25-AO-B, out: R25-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(z, {twist}) Trans(0, 0, {extension})"
    mass: "0.56 * {extension} + 0.638"
    com: [0, 0, "{extension} / 2"]
  # R25-R8 links (e = 0.0275 m)
  R25-R8_link:
    kind: link
    description: "R25-R8 link, RightAngle -> RightAngle"
    interfaces: {in: R25-AO-B, out: R8-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Trans(0, 0, 0.0275) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.0275)"
    mass: "0.56 * {extension} + 0.525"
    com: ["{extension} / 2", 0, 0.0275]
  R25-R8_link_from_inline:
    kind: link
    description: "R25-R8 link, Inline -> RightAngle"
    interfaces: {in: R25-AO-B, out: R8-AH-B}
    params: {extension: 0.325, twist: 0}
    L: "Rot(y, -90) Trans({extension}, 0, 0) Rot(x, {twist}) Trans(0, 0, 0.0275)"
    mass: "0.56 * {extension} + 0.526"
    com: [0, 0, "{extension} / 2"]
  # end effectors
  X5Parallel: {kind: link, L: "Trans(0, 0, 0.095)", description: "X5 parallel jaw gripper end-effector frame", interfaces: {in: X-AO-B, out: none}, mass: 0.2464, com: [0, 0, 0.045]}
  R8Parallel: {kind: link, L: "Trans(0, 0, 0.095)", description: "R8 parallel jaw gripper end-effector frame", interfaces: {in: R8-AO-B, out: none}, mass: 0.2464, com: [0, 0, 0.045]}
  Custom:
    kind: link
    description: "Custom end effector: output_trans (x, y, z) then output_rot (roll, pitch, yaw)"
    interfaces: {out: none}
    params: {x: 0, y: 0, z: 0, roll: 0, pitch: 0, yaw: 0}
    L: "Trans({x}, {y}, {z}) Rot(z, {yaw}) Rot(y, {pitch}) Rot(x, {roll})"
    mass: 0
