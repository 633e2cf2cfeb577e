name: inf_transform
catalog: ../../../modules_db/rmms.yaml
tool: {xyz: [0, 0, .inf]}
sequence: [roll_base]
