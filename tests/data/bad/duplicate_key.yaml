name: duplicate_key
catalog: ../../../modules_db/rmms.yaml
sequence: [roll_base]
sequence: [pivot_a]
