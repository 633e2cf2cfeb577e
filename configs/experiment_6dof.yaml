# The paper's Table 1 experiment (rmms experiment singularity) on the arm of configs/rmms_6dof.yaml.
# 6-DOF arm with a spherical wrist: waist roll, shoulder and elbow pivots (with their axial
# offsets), then roll-pitch-roll wrist modules whose three axes meet in one point.
name: experiment_6dof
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
experiment:
  description: >-
    6-DOF arm with the elbow 0.35 deg from stretched (omega = 1.6E-3 on the scaled arm, as in the
    paper's Table 1); the tool moves 1 mm outward along the shoulder -> wrist-centre line with its
    orientation fixed, past the reach of the stretched arm.
  start: [0, 20, 0.35, 0, 30, 0]
  task: full
  eps: 1.0e-4
  max_iter: 10
  path:
    - {translate: [0.0003192, 0, 0.0009477], steps: 10}
