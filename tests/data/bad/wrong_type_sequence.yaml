name: wrong_type_sequence
catalog: ../../../modules_db/rmms.yaml
sequence: roll_base
