"""The command line (``rmms``): the click commands and their rich rendering, nothing else.

Every module here imports click or rich; what a Python user needs too (loading an arm,
choosing the IK method, batch files and runs, plot geometry) lives in the library
packages before it. The console script is :func:`rmms_cli.__main__.run` (signal
handlers first, then this group); ``main`` is the click group.
"""

from __future__ import annotations

from rmms_cli.cli.main import main

__all__ = ["main"]
