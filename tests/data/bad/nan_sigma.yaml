name: nan_sigma
catalog: ../../../modules_db/rmms.yaml
sequence:
  - {module: roll_base, sigma: .nan}
