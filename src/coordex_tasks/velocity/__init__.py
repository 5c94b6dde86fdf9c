from coordex_tasks.velocity.velocity_env_cfg import G1VelocityCfg

__all__ = ["G1VelocityCfg"]
