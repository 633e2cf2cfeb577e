"""Batch runs over files of any size: input readers (:mod:`~rmms_cli.batch.inputs`), output files with their lock and
resume scan (:mod:`~rmms_cli.batch.outputs`), the chunked runner (:mod:`~rmms_cli.batch.runner`) and the ``fk``/``ik``
jobs with their column layouts (:mod:`~rmms_cli.batch.jobs`)."""
