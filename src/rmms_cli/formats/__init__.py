"""File formats at the edge: YAML catalogs and assemblies, URDF (units are converted to SI here, once)."""
