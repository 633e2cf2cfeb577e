name: inf_in_string
catalog: ../../../modules_db/rmms.yaml
tool: "Trans(0, 0, 1e999)"
sequence: [roll_base]
