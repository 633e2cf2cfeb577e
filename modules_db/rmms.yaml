# The RMMS module catalog: geometry of every module as homogeneous transforms.
# Connector frames all share one orientation (z along the module, out of the upper connector),
# so stacking modules is the identity transform; a twist sigma about z may be added between them.
units: {length: m, angle: deg}
modules:
  # Links (paper, Figure 1): L = Trans(0, 0, w), lower connector -> upper connector.
  link_100: {kind: link, L: "Trans(0, 0, 0.10)"}
  link_200: {kind: link, L: "Trans(0, 0, 0.20)"}
  link_300: {kind: link, L: "Trans(0, 0, 0.30)"}
  link_400: {kind: link, L: "Trans(0, 0, 0.40)"}
  link_bend90:
    kind: link
    description: elbow link that turns the module axis by 90 degrees about connector y
    L: "Trans(0, 0, 0.08) Rot(y, 90) Trans(0, 0, 0.08)"

  # Pivot joint (paper, Figure 2): axis across the module, the upper connector is offset along the
  # axis by h = 0.08 (this y offset is what the paper's footnote 4 says DH cannot reach directly).
  pivot_a:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.05) Rot(x, -90)"        # wa = 0.05
    Ju: "Trans(0, -0.04, 0.08) Rot(x, 90)"     # wb = 0.04, h = 0.08
    limits: [-170, 170]
  # A pivot with its upper connector on the module centre line (no offset along the axis).
  pivot_c:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.05) Rot(x, -90)"
    Ju: "Rot(x, 90) Trans(0, 0, 0.05)"
    limits: [-150, 150]

  # Roll ("rotate") joint: axis along the connector z axis.
  roll_base:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.06)"
    Ju: "Trans(0, 0, 0.06)"
    limits: [-180, 180]
  roll_a:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.04)"
    Ju: "Trans(0, 0, 0.04)"
    limits: [-170, 170]

  # Elbow with an offset: the upper connector is displaced 0.05 m sideways from the joint axis plane.
  elbow_offset:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.06) Rot(x, -90)"
    Ju: "Trans(0.05, -0.06, 0) Rot(x, 90)"
    limits: [-135, 135]

  # Prismatic joint: slides along the connector axis, stroke 0.3 m.
  slide_300:
    kind: joint
    joint: prismatic
    Jo: "Trans(0, 0, 0.05)"
    Ju: "Trans(0, 0, 0.05)"
    limits: [0, 0.3]

  # Compact wrist modules: roll axes on the centre line and a pitch axis crossing it, so
  # roll-pitch-roll makes a spherical wrist.
  wrist_roll:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.02)"
    Ju: "Trans(0, 0, 0.02)"
    limits: [-170, 170]
  wrist_pitch:
    kind: joint
    joint: revolute
    Jo: "Trans(0, 0, 0.04) Rot(x, -90)"
    Ju: "Rot(x, 90) Trans(0, 0, 0.04)"
    limits: [-120, 120]
