"""The process around a run: stop signals (:mod:`~rmms_cli.process.signals`) and the standard streams
(:mod:`~rmms_cli.process.streams`). Pure standard library, so that the console script can load it before anything else."""
