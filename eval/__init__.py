"""eval: the evaluation: exact metrics (pure functions), one module per task behind a registry (tasks.py), reports."""
