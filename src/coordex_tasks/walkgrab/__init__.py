"""WalkGrab: grasp a bottle from a side table without stopping, on the frozen body and hand priors."""

from coordex_tasks.walkgrab import walkgrab_env_cfg  # noqa: F401  (registers the task)
from coordex_tasks.walkgrab import ablations  # noqa: F401  (registers the variants)
