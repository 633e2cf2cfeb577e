name: not_rigid_last_row
catalog: ../../../modules_db/rmms.yaml
base: {matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]}
sequence: [roll_base]
