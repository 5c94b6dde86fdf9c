"""Scripted operators that record each task's demonstrations (`coordex-demos task=Name`)."""

from coordex_tasks.demos import walkgrab  # noqa: F401  (registers the recipe)
from coordex_tasks.demos import walkpickturn  # noqa: F401  (registers the WalkPickTurn operator)
from coordex_tasks.demos import openfridge  # noqa: F401  (registers the OpenFridge operator)
