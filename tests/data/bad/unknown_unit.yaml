name: unknown_unit
units: {length: inch, angle: deg}
catalog: ../../../modules_db/rmms.yaml
sequence: [roll_base]
