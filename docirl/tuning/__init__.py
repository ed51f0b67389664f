"""Tuning studies, apart from the job runner: every setting chosen by measurement, on seeds that no
reported number uses. ``choices`` (the tuning seeds and the record of every chosen value), ``plan``
(the one-factor-at-a-time protocol and its selection rule), ``learnability`` (can a budget learn a task),
and the one-off measurements behind DDM defaults (``bayes_tuning``, ``noise_range``, ``lr_schedule``,
their resumable files ``measurement_file``)."""
