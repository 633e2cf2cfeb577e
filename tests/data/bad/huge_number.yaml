name: huge_number
catalog: ../../../modules_db/rmms.yaml
sequence:
  - {module: roll_base, sigma: 1.0e+300}
