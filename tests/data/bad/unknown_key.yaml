name: unknown_key
catalog: ../../../modules_db/rmms.yaml
sequense: [roll_base]
