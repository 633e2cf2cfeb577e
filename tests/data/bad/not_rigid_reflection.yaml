name: not_rigid_reflection
catalog: ../../../modules_db/rmms.yaml
tool: {matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1, 0.1], [0, 0, 0, 1]]}
sequence: [roll_base]
