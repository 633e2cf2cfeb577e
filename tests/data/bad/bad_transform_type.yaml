name: bad_transform_type
catalog: ../../../modules_db/rmms.yaml
base: 42
sequence: [roll_base]
