name: unknown_module
catalog: ../../../modules_db/rmms.yaml
sequence:
  - {module: roll_base}
  - {module: pivot_a}
  - {module: pivot_z}
