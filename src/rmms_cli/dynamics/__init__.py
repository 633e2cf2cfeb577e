"""Rigid-body inertials, their placement in the DH frames, gravity torques and inverse dynamics over batches."""
