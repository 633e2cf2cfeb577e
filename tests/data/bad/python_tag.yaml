name: !!python/object/apply:os.system ["echo pwned"]
catalog: ../../../modules_db/rmms.yaml
sequence: [roll_base]
