"""Managers: each turns a dataclass of term configs into batched tensors every step."""

from coordex.managers.action_manager import ActionManager, ActionTerm, ActionTermCfg
from coordex.managers.command_manager import CommandManager, CommandTerm, CommandTermCfg
from coordex.managers.curriculum_manager import CurriculumManager, CurriculumTermCfg
from coordex.managers.event_manager import EventManager, EventTermCfg
from coordex.managers.metrics_manager import MetricsManager, MetricTermCfg
from coordex.managers.noise import GaussianNoiseCfg, UniformNoiseCfg
from coordex.managers.observation_manager import ObservationManager, ObsGroupCfg, ObsTermCfg
from coordex.managers.profile import ProfileRecorder, ProfileTermCfg
from coordex.managers.reward_manager import RewardManager, RewardTermCfg
from coordex.managers.term import TermCfg, term
from coordex.managers.termination_manager import TerminationManager, TerminationTermCfg

__all__ = [
  "ActionManager", "ActionTerm", "ActionTermCfg", "CommandManager", "CommandTerm", "CommandTermCfg",
  "CurriculumManager", "CurriculumTermCfg", "EventManager", "EventTermCfg", "GaussianNoiseCfg",
  "MetricTermCfg", "MetricsManager", "ObsGroupCfg", "ObsTermCfg", "ObservationManager", "ProfileRecorder",
  "ProfileTermCfg", "RewardManager",
  "RewardTermCfg", "TermCfg", "TerminationManager", "TerminationTermCfg", "UniformNoiseCfg", "term",
]
