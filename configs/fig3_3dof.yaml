# A 3-DOF arm like the paper's Figure 3: a rotation joint, then two pivots. The pivots carry their
# upper connector 0.08 m along their axis (the y offset of the paper's footnote 4).
name: fig3_3dof
catalog: ../modules_db/rmms.yaml
base: "Trans(0, 0, 0)"
sequence:
  - {module: roll_base}
  - {module: pivot_a}
  - {module: link_200, sigma: 90}
  - {module: pivot_a, sigma: -90}
  - {module: link_200}
tool: "Trans(0, 0, 0.05)"
