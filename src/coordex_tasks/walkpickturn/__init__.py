"""WalkPickTurn: pick the cube from the table and turn 180 degrees holding it, with NoDemoRSI."""

from coordex_tasks.walkpickturn import walkpickturn_env_cfg  # noqa: F401  (registers the task)
