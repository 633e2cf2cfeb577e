name: missing_sequence
catalog: ../../../modules_db/rmms.yaml
