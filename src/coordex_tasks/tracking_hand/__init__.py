"""The floating hands (WUJI, Dex3-1): their motion library and the hand-tracking teachers' tasks."""

from coordex_tasks.tracking_hand.hand_grasp_env_cfg import HandGraspTrackingCfg
from coordex_tasks.tracking_hand.hand_tracking_env_cfg import HandTrackingCfg, HandTrackingDex3Cfg

__all__ = ["HandGraspTrackingCfg", "HandTrackingCfg", "HandTrackingDex3Cfg"]
