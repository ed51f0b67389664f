"""Measurements of the models and learners: Table I's accuracy metrics (``table1``), the probes of
notebooks 02-04 (``analysis``: held-out accuracy, calibration, uncertainty and TSR probes) and the
IRL diagnostics on a policy's own states (``diagnostics``). They read models; they define none."""
