"""Reproductions of the paper's experiments (section 4.3)."""
