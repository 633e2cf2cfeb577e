# Cylindrical arm with two prismatic joints: waist roll, vertical slide, a 90-degree bend link,
# a horizontal (radial) slide and a wrist roll.
name: cylindrical_rppr
catalog: ../modules_db/rmms.yaml
sequence:
  - {module: roll_base}
  - {module: slide_300}
  - {module: link_bend90}
  - {module: slide_300}
  - {module: wrist_roll}
tool: "Trans(0, 0, 0.05)"
