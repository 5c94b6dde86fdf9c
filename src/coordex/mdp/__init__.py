"""Reusable MDP terms: observations, rewards, terminations, events, commands and actions."""

from coordex.mdp.actions import (  # noqa: F401  (re-exported)
  CommandedJointPositionAction,
  CommandedJointPositionActionCfg,
  JointPositionAction,
  JointPositionActionCfg,
)
from coordex.mdp.commands import (  # noqa: F401  (re-exported)
  JointTargetCommand,
  JointTargetCommandCfg,
  UniformVelocityCommand,
  UniformVelocityCommandCfg,
)
from coordex.mdp.events import *  # noqa: F403
from coordex.mdp.motion_command import (  # noqa: F401  (re-exported)
  MotionCommand,
  MotionCommandCfg,
  motion_ended,
  reset_to_motion,
)
from coordex.mdp.observations import *  # noqa: F403
from coordex.mdp.rewards import *  # noqa: F403
from coordex.mdp.terminations import *  # noqa: F403
