"""Behaviour policies: training (``docirl.policies.train``), selection and loading."""
