from coordex_tasks.cartpole.cartpole_env_cfg import CartpoleCfg

__all__ = ["CartpoleCfg"]
