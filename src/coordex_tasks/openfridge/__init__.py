"""OpenFridge: open the fridge door past 60 degrees while stepping back, on the frozen priors."""

from coordex_tasks.openfridge import openfridge_env_cfg  # noqa: F401  (registers the task)
