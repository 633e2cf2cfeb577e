# The paper's Table 1 experiment (rmms experiment singularity) on the arm of configs/planar_3dof.yaml.
# Planar 3-DOF arm (the paper's Figures 6-7): three parallel pivot axes along world z, links in
# the world x-y plane. The base turns the connector frame so that the pivot axis (connector y) is
# world z and the module axis (connector z) is world x.
name: experiment_planar_3dof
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
experiment:
  description: >-
    Planar 3-DOF arm nearly stretched (elbow at 2.3 deg, omega = 4.0E-2 on the scaled arm, as in the
    paper's Table 1); the tool moves 0.5 mm outward along world x with its heading fixed, which is
    3.4e-4 m beyond the reach: toward and through the stretched singularity.
  start: [0, 2.3, 0]
  task: planar
  eps: 1.0e-4
  max_iter: 10
  path:
    - {translate: [0.0005, 0, 0], steps: 10}
