"""Build a recipe's recording env, load its leg controller and record: what `coordex-demos` runs."""

from __future__ import annotations

from pathlib import Path

from coordex.motion.demo_cfg import DemoCfg
from coordex.motion.recorder import RecordReport, record


def leg_policy_dir(cfg: DemoCfg) -> Path:
  from coordex.assets import assets_dir

  path = Path(cfg.leg_policy)
  return path if path.is_absolute() else assets_dir() / path


def collect(cfg: DemoCfg, num: int, seed: int, out: Path, device: str = "cpu", progress: bool = True) -> RecordReport:
  """Record `num` attempts of the recipe's task into `out` (clips of the successes and report.json)."""
  from coordex.envs import ManagerBasedRlEnv
  from coordex.train.checkpoint import latest_checkpoint, read_run_info
  from coordex.train.play import load_policy

  env_cfg = cfg.env_cfg(min(cfg.num_worlds, num))
  env_cfg.device = device
  env = ManagerBasedRlEnv(env_cfg)
  checkpoint = latest_checkpoint(leg_policy_dir(cfg))
  vec_env, policy = load_policy(env, env_cfg, checkpoint, read_run_info(checkpoint))
  return record(env, policy, cfg.settings(), cfg.demo_name, attempts=num, seed=seed, out_dir=out, vec_env=vec_env,
                progress=progress)
