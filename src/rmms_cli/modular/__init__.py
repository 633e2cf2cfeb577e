"""Modules, assemblies and the modular forward kinematics (paper, section 3): the ground truth every other computation is tested against."""
