name: recursive_alias
catalog: ../../../modules_db/rmms.yaml
sequence: &seq
  - roll_base
  - *seq
