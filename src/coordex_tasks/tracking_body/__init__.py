from coordex_tasks.tracking_body.body_tracking_env_cfg import BodyTrackingCfg

__all__ = ["BodyTrackingCfg"]
