name: wrong_type_sigma
catalog: ../../../modules_db/rmms.yaml
sequence:
  - {module: roll_base}
  - {module: pivot_a}
  - {module: link_200}
  - {module: pivot_a, sigma: ninety}
