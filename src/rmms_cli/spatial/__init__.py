"""SE(3) maths over numpy arrays (single transforms and batches) and the transform notation of the YAML files."""
