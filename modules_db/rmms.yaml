# The RMMS module catalog: geometry of every module as homogeneous transforms.
# Connector frames all share one orientation (z along the module, out of the upper connector),
# so stacking modules is the identity transform; a twist sigma about z may be added between them.
#
# The physics here is ILLUSTRATIVE, not measured: plausible numbers for modules of this size
# (aluminium tubes of 40 mm radius, 0.15 kg of connectors and 1.5 kg/m of tube; actuator housings
# of 0.35 to 2.2 kg), so that `rmms torque` and URDF export have something to work with. mass in kg;
# com in m, in the module's input frame (its lower connector); inertia in kg*m^2 about the CoM,
# [ixx, iyy, izz, ixy, ixz, iyz]; effort in N*m (N for the slide); velocity in deg/s (m/s for the slide).
# The collision primitives are ILLUSTRATIVE too: capsules along the tubes, spheres, capsules and cylinders
# for the housings, sized to the numbers above; in m, in the module's input frame at q = 0; `body: output`
# marks the part a joint moves (see docs/collision.md).
# A joint module's body is its housing and output flange, carried by the link before its joint.
units: {length: m, angle: deg}
modules:
  # Links (paper, Figure 1): L = Trans(0, 0, w), lower connector -> upper connector.
  # Thin-walled tubes: ixx = iyy = m (r^2/2 + w^2/12), izz = m r^2 with r = 0.04 m.
  link_100: {kind: link, L: "Trans(0, 0, 0.10)", mass: 0.3, com: [0, 0, 0.05], inertia: [0.00049, 0.00049, 0.00048, 0, 0, 0], collision: [{capsule: {a: [0, 0, 0.04], b: [0, 0, 0.06], radius: 0.04}}]}
  link_200: {kind: link, L: "Trans(0, 0, 0.20)", mass: 0.45, com: [0, 0, 0.1], inertia: [0.00186, 0.00186, 0.00072, 0, 0, 0], collision: [{capsule: {a: [0, 0, 0.04], b: [0, 0, 0.16], radius: 0.04}}]}
  link_300: {kind: link, L: "Trans(0, 0, 0.30)", mass: 0.6, com: [0, 0, 0.15], inertia: [0.00498, 0.00498, 0.00096, 0, 0, 0], collision: [{capsule: {a: [0, 0, 0.04], b: [0, 0, 0.26], radius: 0.04}}]}
  link_400: {kind: link, L: "Trans(0, 0, 0.40)", mass: 0.75, com: [0, 0, 0.2], inertia: [0.0106, 0.0106, 0.0012, 0, 0, 0], collision: [{capsule: {a: [0, 0, 0.04], b: [0, 0, 0.36], radius: 0.04}}]}
  link_bend90:
    kind: link
    description: elbow link that turns the module axis by 90 degrees about connector y
    L: "Trans(0, 0, 0.08) Rot(y, 90) Trans(0, 0, 0.08)"
    mass: 0.36                                 # two 0.08 m tubes
    com: [0.02, 0, 0.06]
    inertia: [0.000672, 0.000768, 0.000672, 0, -0.000144, 0]
    collision:
      - {capsule: {a: [0, 0, 0.04], b: [0, 0, 0.08], radius: 0.04}}
      - {capsule: {a: [0, 0, 0.08], b: [0.04, 0, 0.08], radius: 0.04}}

  # Pivot joint (paper, Figure 2): axis across the module, the upper connector is offset along the
  # axis by h = 0.08 (this y offset is what the paper's footnote 4 says DH cannot reach directly).
  pivot_a:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.05) Rot(x, -90)"        # wa = 0.05
    Ju: "Trans(0, -0.04, 0.08) Rot(x, 90)"     # wb = 0.04, h = 0.08
    limits: [-170, 170]
    effort: 45
    velocity: 90
    mass: 1.3
    com: [0, 0.03, 0.05]
    inertia: [0.0016, 0.0014, 0.0012, 0, 0, 0]
    collision:                                 # housing across the axis; the flange offset along it
      - {capsule: {a: [0, -0.03, 0.05], b: [0, 0.03, 0.05], radius: 0.05}}
      - {capsule: {a: [0, 0.05, 0.05], b: [0, 0.08, 0.05], radius: 0.04, body: output}}
  # A pivot with its upper connector on the module centre line (no offset along the axis).
  pivot_c:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.05) Rot(x, -90)"
    Ju: "Rot(x, 90) Trans(0, 0, 0.05)"
    limits: [-150, 150]
    effort: 35
    velocity: 90
    mass: 1.1
    com: [0, 0, 0.05]
    inertia: [0.0013, 0.0013, 0.0009, 0, 0, 0]
    collision:
      - {capsule: {a: [0, -0.03, 0.05], b: [0, 0.03, 0.05], radius: 0.05}}
      - {capsule: {a: [0, 0, 0.05], b: [0, 0, 0.07], radius: 0.03, body: output}}

  # Roll ("rotate") joint: axis along the connector z axis.
  roll_base:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.06)"
    Ju: "Trans(0, 0, 0.06)"
    limits: [-180, 180]
    effort: 60
    velocity: 90
    mass: 1.6
    com: [0, 0, 0.06]
    inertia: [0.00292, 0.00292, 0.002, 0, 0, 0]
    collision:                                 # a round housing and the rotating top
      - {cylinder: {a: [0, 0, 0], b: [0, 0, 0.06], radius: 0.06}}
      - {cylinder: {a: [0, 0, 0.06], b: [0, 0, 0.12], radius: 0.05, body: output}}
  roll_a:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.04)"
    Ju: "Trans(0, 0, 0.04)"
    limits: [-170, 170]
    effort: 20
    velocity: 120
    mass: 0.9
    com: [0, 0, 0.04]
    inertia: [0.000936, 0.000936, 0.000911, 0, 0, 0]
    collision: [{sphere: {center: [0, 0, 0.04], radius: 0.045}}]

  # Elbow with an offset: the upper connector is displaced 0.05 m sideways from the joint axis plane.
  elbow_offset:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.06) Rot(x, -90)"
    Ju: "Trans(0.05, -0.06, 0) Rot(x, 90)"
    limits: [-135, 135]
    effort: 40
    velocity: 90
    mass: 1.2
    com: [0.02, 0, 0.06]
    inertia: [0.0017, 0.0019, 0.0011, 0, 0, 0]
    collision:
      - {box: {center: [0, 0, 0.04], size: [0.1, 0.1, 0.08]}}
      - {capsule: {a: [0.05, 0, 0.06], b: [0.05, 0, 0.085], radius: 0.035, body: output}}

  # Prismatic joint: slides along the connector axis, stroke 0.3 m.
  slide_300:
    kind: joint
    joint: prismatic
    Jo: "Trans(0, 0, 0.05)"
    Ju: "Trans(0, 0, 0.05)"
    limits: [0, 0.3]
    effort: 300                                # N
    velocity: 0.25                             # m/s
    mass: 2.2
    com: [0, 0, 0.1]
    inertia: [0.0225, 0.0225, 0.0015, 0, 0, 0]
    collision:                                 # the housing and the carriage that slides
      - {box: {center: [0, 0, 0.025], size: [0.1, 0.1, 0.05]}}
      - {capsule: {a: [0, 0, 0.05], b: [0, 0, 0.07], radius: 0.04, body: output}}

  # Compact wrist modules: roll axes on the centre line and a pitch axis crossing it, so
  # roll-pitch-roll makes a spherical wrist.
  wrist_roll:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.02)"
    Ju: "Trans(0, 0, 0.02)"
    limits: [-170, 170]
    effort: 6
    velocity: 180
    mass: 0.35
    com: [0, 0, 0.02]
    inertia: [0.000154, 0.000154, 0.000214, 0, 0, 0]
    collision: [{sphere: {center: [0, 0, 0.02], radius: 0.028}}]
  wrist_pitch:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.04) Rot(x, -90)"
    Ju: "Rot(x, 90) Trans(0, 0, 0.04)"
    limits: [-120, 120]
    effort: 8
    velocity: 180
    mass: 0.45
    com: [0, 0, 0.04]
    inertia: [0.00025, 0.00025, 0.0002, 0, 0, 0]
    collision: [{sphere: {center: [0, 0, 0.04], radius: 0.035}}]
