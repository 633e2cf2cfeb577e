name: a
catalog: ../../../modules_db/rmms.yaml
sequence: [roll_base]
---
name: b
