name: unknown_angle_unit
units: {length: mm, angle: degree}
catalog: ../../../modules_db/rmms.yaml
sequence: [roll_base]
