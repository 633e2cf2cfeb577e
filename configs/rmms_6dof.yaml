# 6-DOF arm with a spherical wrist: waist roll, shoulder and elbow pivots (with their axial
# offsets), then roll-pitch-roll wrist modules whose three axes meet in one point.
name: rmms_6dof
catalog: ../modules_db/rmms.yaml
sequence:
  - {module: roll_base}
  - {module: pivot_a}
  - {module: link_400}
  - {module: pivot_a, sigma: 180}
  - {module: link_300}
  - {module: wrist_roll}
  - {module: wrist_pitch}
  - {module: wrist_roll}
tool: "Trans(0, 0, 0.08)"
