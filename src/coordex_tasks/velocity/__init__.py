from coordex_tasks.velocity.g1_wuji_env_cfg import G1WujiVelocityCfg
from coordex_tasks.velocity.velocity_env_cfg import G1VelocityCfg

__all__ = ["G1VelocityCfg", "G1WujiVelocityCfg"]
