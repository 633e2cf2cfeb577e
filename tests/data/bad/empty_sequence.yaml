name: empty_sequence
catalog: ../../../modules_db/rmms.yaml
sequence: []
