# Planar 3-DOF arm (the paper's Figures 6-7): three parallel pivot axes along world z, links in
# the world x-y plane. The base turns the connector frame so that the pivot axis (connector y) is
# world z and the module axis (connector z) is world x.
name: planar_3dof
catalog: ../modules_db/rmms.yaml
base: "Rot(x, 90) Rot(y, 90)"
sequence:
  - {module: pivot_c}
  - {module: link_300}
  - {module: pivot_c}
  - {module: link_300}
  - {module: pivot_c}
  - {module: link_100}
tool: "Trans(0, 0, 0.05)"
