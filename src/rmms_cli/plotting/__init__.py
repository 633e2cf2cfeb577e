"""Pictures of an arm: :mod:`~rmms_cli.plotting.geometry` (numpy only) and :mod:`~rmms_cli.plotting.figures` (matplotlib, the ``plot`` extra)."""
