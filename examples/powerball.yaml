# A catalog with a module of two joints (the shape of a Schunk PowerBall: two revolute axes that
# cross inside one housing) and a tube. The numbers are ILLUSTRATIVE, not Schunk's data.
# The frames of a module with 'joints' (docs/catalog.md):
#   joints[0].Jo: lower connector -> origin of joint 1;  joints[i].Jo: frame of joint i (moved by q_i) -> origin of joint i+1;
#   Ju: frame of the last joint (moved by its q) -> upper connector.
#   joints[0]'s body (mass, com, inertia) is in the lower connector frame, joints[i]'s in the frame of joint i;
#   distal: the body after the last joint, in its frame.
units: {length: m, angle: deg}
modules:
  tube_300: {kind: link, L: "Trans(0, 0, 0.3)", mass: 0.6, com: [0, 0, 0.15], inertia: [0.00498, 0.00498, 0.00096, 0, 0, 0]}
  powerball:
    kind: joint
    description: two crossing revolute axes in one housing, roll then pitch
    joints:
      - joint: revolute
        Jo: "Trans(0, 0, 0.09)"                # lower connector -> joint 1 (roll, about the module axis)
        limits: [-170, 170]
        effort: 176
        velocity: 72
        mass: 1.1                              # the housing, in the lower connector frame
        com: [0, 0, 0.05]
        inertia: [0.003, 0.003, 0.002, 0, 0, 0]
      - joint: revolute
        Jo: "Rot(x, -90)"                      # joint 1's frame -> joint 2 (pitch), crossing joint 1
        limits: [-110, 110]
        effort: 64
        velocity: 72
        mass: 0.7                              # the body between the joints, in joint 1's frame
        com: [0, 0, 0.03]
        inertia: [0.001, 0.001, 0.0008, 0, 0, 0]
    Ju: "Rot(x, 90) Trans(0, 0, 0.07)"         # joint 2's frame -> upper connector
    distal: {mass: 0.25, com: [0, -0.05, 0]}   # the output flange, in joint 2's frame
