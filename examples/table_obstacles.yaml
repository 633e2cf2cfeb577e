# Obstacles beside an arm standing at the world origin (docs/collision.md, `rmms plot --obstacles`):
# primitives in the world frame, metres and degrees.
units: {length: m, angle: deg}
obstacles:
  - {box: {center: [0.45, 0, 0.2], size: [0.4, 0.6, 0.05]}}                   # a table top
  - {cylinder: {a: [0.45, 0, 0], b: [0.45, 0, 0.175], radius: 0.03}}          # its leg
  - {sphere: {center: [-0.05, 0.35, 0.45], radius: 0.08}}                     # a lamp
  - {box: {center: [-0.35, -0.2, 0.3], size: [0.05, 0.5, 0.6], rpy: [0, 0, 30]}}  # a panel
