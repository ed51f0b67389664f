"""The paper layer: a budget of ``docirl.config`` turned into the concrete configs the core takes.

The core (``docirl.data``, ``docirl.dynamics``, ``docirl.irl``, ``docirl.rl``) knows no budget, cache
or file layout; the entry points (the command lines, a notebook's ``setup``, ``run_experiment``, the
campaign) resolve the budget once and hand a ``Budget`` to these functions, which hand concrete
configs down. Modules: ``data`` (data sizes and loading), ``model_configs`` (each dynamics model's
config), ``methods`` (each named method's config), ``store`` (where models are cached, and the keys
that compare them).
"""
