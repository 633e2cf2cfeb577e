"""Denavit-Hartenberg tables and their automatic generation from the module geometry (paper, section 3.1)."""
