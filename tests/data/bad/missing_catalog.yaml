name: missing_catalog
catalog: no_such_catalog.yaml
sequence: [roll_base]
