"""coordex: manager-based RL for humanoid loco-manipulation on MuJoCo-Warp."""

__version__ = "0.1.0"
