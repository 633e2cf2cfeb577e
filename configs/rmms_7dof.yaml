# Redundant 7-DOF arm: alternating roll and pivot modules (an anthropomorphic S-R-S layout).
name: rmms_7dof
catalog: ../modules_db/rmms.yaml
sequence:
  - {module: roll_base}
  - {module: pivot_c}
  - {module: link_200}
  - {module: roll_a}
  - {module: pivot_c}
  - {module: link_200}
  - {module: roll_a}
  - {module: pivot_c}
  - {module: link_100}
  - {module: wrist_roll}
tool: "Trans(0, 0, 0.06)"
