"""The floating WUJI hand: its motion library and the hand-tracking teacher's task."""

from coordex_tasks.tracking_hand.hand_tracking_env_cfg import HandTrackingCfg

__all__ = ["HandTrackingCfg"]
