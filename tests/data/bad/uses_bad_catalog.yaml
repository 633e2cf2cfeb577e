name: uses_bad_catalog
catalog: catalog_bad.yaml
sequence: [good]
