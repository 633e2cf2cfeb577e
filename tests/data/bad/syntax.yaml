# bad YAML syntax: an unclosed flow sequence
name: syntax
catalog: ../../../modules_db/rmms.yaml
sequence: [roll_base, pivot_a
