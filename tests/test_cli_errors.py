"""Bad input through the real entry points: one `error:` line naming what was wrong, exit code 1,
no traceback, and nothing written."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch

from coordex.cli import bench as bench_cli
from coordex.cli import eval as eval_cli
from coordex.cli import train as train_cli

POLICIES = Path(__file__).resolve().parents[1] / "assets" / "policies"


def _fails(main, argv: list[str], *fragments: str) -> None:
  with pytest.raises(SystemExit) as info:
    main(argv)
  message = str(info.value.code)
  assert message.startswith("error: ") and "\n" not in message, message
  for fragment in fragments:
    assert fragment in message, message


def test_missing_motion_files_stop_before_the_env_is_built(tmp_path):
  _fails(train_cli.main, ["task=BodyTracking", f"commands.motion.motions={tmp_path / 'nowhere'}", f"log_root={tmp_path}",
                          "device=cpu"], "commands.motion.motions", "nowhere", "no such reference-motion file")
  assert not any(tmp_path.iterdir())


def test_reference_clips_of_another_robot_are_refused_by_the_tracking_teachers(tmp_path):
  demos = Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab"
  # The whole robot's demonstrations given to the floating hand's teacher, and to the Dex3-1 hand's.
  _fails(train_cli.main, ["task=HandTracking", f"commands.motion.motions={demos}", f"log_root={tmp_path}", "device=cpu"],
         "walkgrab_s0_000.npz", "has 49 joints, the robot has 20")
  _fails(train_cli.main, ["task=HandTrackingDex3", f"commands.motion.motions={demos}", f"log_root={tmp_path}",
                          "device=cpu"], "has 49 joints, the robot has 7")
  assert not any(tmp_path.iterdir())


def test_a_missing_teacher_stops_a_distillation_run_before_the_env_is_built(tmp_path):
  _fails(train_cli.main, ["task=BodyPrior", f"agent.teacher={tmp_path / 'gone'}", f"log_root={tmp_path}", "device=cpu"],
         "agent.teacher=", "no such run folder or checkpoint")
  _fails(train_cli.main, ["task=BodyPrior", "agent.teacher=", f"log_root={tmp_path}", "device=cpu"], "agent.teacher is empty")
  assert not any(tmp_path.iterdir())


def test_a_corrupted_checkpoint_is_refused_with_its_path(tmp_path):
  run = tmp_path / "run"
  shutil.copytree(POLICIES / "g1_velocity", run)
  (run / "model_993.pt").write_bytes(b"not a checkpoint")
  _fails(eval_cli.main, [f"checkpoint={run}", "episodes=1", "scene.num_envs=2", "device=cpu"],
         "model_993.pt", "not a readable checkpoint")


def test_a_checkpoint_copied_into_the_wrong_run_is_refused_by_its_own_sizes(tmp_path):
  # The G1 leg controller's weights under a run file that says G1Velocity: task.json agrees, the tensors do not.
  run = tmp_path / "run"
  shutil.copytree(POLICIES / "g1_velocity", run)
  (run / "model_993.pt").unlink()
  hand_teacher = POLICIES / "hand_grasp_tracking_wuji" / "model_386.pt"
  torch.save(torch.load(hand_teacher, weights_only=False), run / "model_993.pt")
  _fails(eval_cli.main, [f"checkpoint={run}", "episodes=1", "scene.num_envs=2", "device=cpu"],
         "model_993.pt", "does not fit the models of this env")


@pytest.mark.parametrize("arg", ["num_envs=0", "num_envs=four", "steps=-3"])
def test_bench_counts_must_be_whole_and_positive(arg):
  _fails(bench_cli.main, ["task=Cartpole", arg, "device=cpu"], arg.split("=")[0])


def test_eval_episode_count_must_be_positive():
  _fails(eval_cli.main, [f"checkpoint={POLICIES / 'g1_velocity'}", "episodes=0", "device=cpu"], "episodes='0'",
         "at least 1")


def test_show_config_lists_every_key_with_its_value_in_override_form(capsys):
  train_cli.main(["task=Cartpole", "--show-config", "agent.max_iterations=7", "device=cpu"])
  lines = capsys.readouterr().out.splitlines()
  assert "agent.max_iterations=7" in lines and "sim.integrator=implicitfast" in lines
  assert all("=" in line for line in lines) and len(lines) > 50
  assert not any(line.startswith("scene=") for line in lines)  # leaves only, not whole sections


def _cli(name: str):
  import importlib

  return importlib.import_module(f"coordex.cli.{name}").main


CLIP = Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab" / "walkgrab_s0_000.npz"


@pytest.mark.parametrize("cli, argv, fragments", [
  ("train", ["task=Cartpole", "device=gpu"], ["device='gpu'", "'cpu', 'cuda' or 'cuda:N'"]),
  ("train", ["task=Cartpole", "resume="], ["resume= is empty"]),
  ("train", ["task=Cartpole", "max_minutes=nan"], ["max_minutes='nan'", "finite"]),
  ("train", ["tsk=Cartpole"], ["'tsk'", "did you mean task=?"]),
  ("train", ["task=Cartpole", "log_root=OUT/afile"], ["log_root=", "is a file"]),
  ("eval", ["task=Cartpole", "episode=5"], ["'episode'", "did you mean episodes=?"]),
  ("eval", ["task=Cartpole", "episodes=1", "episodes=abc"], ["episodes= is given twice", "'1' and 'abc'"]),
  ("eval", ["task=Cartpole", "json=OUT/missing/e.json"], ["json=", "missing", "does not exist"]),
  ("eval", ["task=Cartpole", "plots=OUT/afile"], ["plots=", "is a file"]),
  ("eval", ["task=Cartpole", "max_minutes=0"], ["max_minutes='0'", "positive"]),
  ("eval", ["plots_from=OUT/none.json", "plots=OUT/p"], ["plots_from=", "no such file", "json= file"]),
  ("eval", ["plots_from=OUT/afile", "plots=OUT/p"], ["plots_from=", "not a coordex-eval json"]),
  ("eval", ["plots_from=OUT/afile"], ["plots_from= needs plots=DIR"]),
  ("eval", ["plots_from=OUT/afile", "plots=OUT/p", "task=Cartpole"], ["takes only plots=DIR", "drop task="]),
  ("eval", ["plots_from=OUT/afile", "plots=OUT/p", "episodes=5"], ["takes only plots=DIR", "drop episodes="]),
  ("train", ["task=WalkGrab", "events.demo_start.share=0.5", "events.demo_start.advance_s=0.5",
             "events.demo_start.success_metric=action_rate"],
   ["success_metric='action_rate' is not a per-episode outcome", "give one of", "'success'"]),
  ("bench", ["task=Cartpole", "json=OUT/missing/b.json"], ["json=", "does not exist"]),
  ("bench", ["task=Cartpole", "json=OUT/b.txt"], ["json=", "give a .json file"]),
  ("bench", ["task=Cartpole", "num_envs=2,,4"], ["num_envs='2,,4'", "separated by commas"]),
  ("play", [f"checkpoint={POLICIES / 'g1_velocity'}", "video=OUT/missing/v.mp4"], ["video=", "does not exist"]),
  ("play", [f"checkpoint={POLICIES / 'g1_velocity'}", "onnx=OUT/p.onnx", "export=OUT/t.npz"],
   ["give one of", "onnx= and export="]),
  ("play", [f"checkpoint={POLICIES / 'g1_velocity'}", "onnx="], ["onnx= is empty", "give a .onnx file"]),
  ("play", [f"checkpoint={POLICIES / 'g1_velocity'}", "export=OUT/t.NPZ"], ["export=", "give a .npz or .csv file"]),
  ("play", [f"checkpoint={POLICIES / 'g1_velocity'}", "video=OUT/v.avi"], ["video=", ".mp4 or .gif or .webm"]),
  ("train", ["task=Cartpole", "init="], ["init= is empty", "a run folder or a model_<it>.pt"]),
  ("demos", [f"play={CLIP}", "video=OUT/missing/x.mp4"], ["video=", "does not exist"]),
  ("demos", ["play=OUT/nope.npz", "video=OUT/x.mp4"], ["play=", "no such reference-motion file"]),
  ("demos", ["hand_library=OUT/lib", "source=OUT/nosuch"], ["source=", "no such reference-motion file"]),
  ("demos", ["hand_library="], ["hand_library= is empty"]),
  ("demos", ["tsk=WalkGrab"], ["'tsk'", "did you mean task=?"]),
  ("demos", ["task=WalkGrab", "video=OUT/x.mp4"], ["video= goes with play=", "the line has task="]),
  ("demos", ["video=OUT/x.mp4"], ["video= goes with play=", "no play= or hand_library="]),
  ("demos", ["task=WalkGrab", "seed=1.5"], ["seed='1.5'", "whole number"]),
  ("pipeline", ["task=WalkGrab", "root=OUT/afile"], ["root=", "is a file"]),
  ("pipeline", ["task=WalkGrab", "root=OUT/pipe", "body_teacher.scene.num_envs=abc"],
   ["stage 'body_teacher'", "scene.num_envs='abc'", "integer"]),
  ("pipeline", ["task=WalkGrab", "root=OUT/pipe", "walkgrab.agent.max_iteration=3"],
   ["stage 'walkgrab'", "'agent.max_iteration'", "did you mean"]),
  ("pipeline", ["task=WalkGrab", "root=OUT/pipe", "shipped="], ["shipped= is empty", "none"]),
  ("pipeline", ["task=WalkGrab", "root=OUT/pipe", "eval.episode=3"], ["'episode'", "eval.episodes"]),
  # Config values that pass their type but that rsl-rl or the env would fail on (or train nonsense with).
  ("train", ["task=Cartpole", "agent.actor.activation=relux"], ["agent.actor.activation='relux'", "elu, selu, relu"]),
  ("train", ["task=Cartpole", "agent.critic.hidden_dims=[]"], ["agent.critic.hidden_dims=", "one or more layer widths"]),
  ("train", ["task=Cartpole", "agent.algorithm.learning_rate=-1e-3"], ["agent.algorithm.learning_rate=-0.001", "above 0"]),
  ("train", ["task=Cartpole", "agent.algorithm.schedule=adaptve"], ["agent.algorithm.schedule='adaptve'", "adaptive, fixed"]),
  ("train", ["task=Cartpole", "agent.algorithm.gamma=1.5"], ["agent.algorithm.gamma=1.5", "[0, 1]"]),
  ("train", ["task=Cartpole", "agent.max_iterations=0"], ["agent.max_iterations=0", "at least 1"]),
  ("train", ["task=WalkGrab", "agent.actor.trunk_dims=[256]"], ["agent.actor.trunk_dims=(256,)", "at least two widths"]),
  ("train", ["task=BodyPrior", "agent.algorithm.kl_anneal_updates=[20,10]"], ["kl_anneal_updates=(20, 10)", "start <= end"]),
  ("train", ["task=BodyPrior", "agent.student.latent_dim=0"], ["agent.student.latent_dim=0", "at least 1"]),
  ("train", ["task=BodyPrior", f"init={POLICIES / 'body_tracking_walkgrab'}"], ["init= starts a PPO run", "agent.teacher"]),
  ("train", ["task=Cartpole", "events.reset_joints.params.position_range=[0.15,-0.15]"],
   ["events.reset_joints.params.position_range=[0.15, -0.15]", "low <= high", "=[-0.15, 0.15]"]),
  ("train", ["task=G1Velocity", "commands.base_velocity.lin_vel_x=[1,-0.5]"], ["commands.base_velocity.lin_vel_x=", "low <= high"]),
  ("train", ["task=Cartpole", "actions.cart.entity=robot"], ["actions.cart.entity='robot'", "entities: cartpole"]),
  ("eval", ["task=Cartpole", "observations.actor.joint_pos.params.entity=pole"],
   ["observations.actor.joint_pos.params.entity='pole'", "no such entity"]),
  ("eval", [f"checkpoint={POLICIES / 'g1_velocity' / 'policy.onnx'}"], ["is a .onnx file, not a checkpoint", "run folder"]),
  ("play", [f"checkpoint={POLICIES / 'g1_velocity'}", "video=/proc/coordex.mp4"], ["video=", "cannot write in /proc"]),
  ("train", ["task=Cartpole", "log_root=/proc/coordex_logs"], ["log_root=", "cannot write in /proc"]),
  ("eval", ["task=Cartpole", f"json=OUT/{'e' * 300}.json"], ["json=...", "a name of 305 bytes", "at most 255"]),
  ("train", ["task=Cartpole", f"log_root=OUT/{'l' * 256}/runs"], ["log_root=...", "at most 255"]),
])
def test_bad_arguments_stop_with_one_line_before_anything_runs(tmp_path, monkeypatch, cli, argv, fragments):
  """Devices, output paths, empty or repeated options, misspelt options and a pipeline's stage settings:
  each refused by name before an env is built or a stage runs, and nothing is written."""
  monkeypatch.chdir(tmp_path)
  (tmp_path / "afile").write_text("")
  _fails(_cli(cli), [a.replace("OUT", str(tmp_path)) for a in argv], *fragments)
  assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a GPU")
@pytest.mark.parametrize("cli", ["train", "eval", "bench", "demos", "pipeline"])
def test_a_gpu_asked_for_on_a_machine_without_one_is_refused_up_front(tmp_path, monkeypatch, cli):
  monkeypatch.chdir(tmp_path)
  argv = {"eval": [f"checkpoint={POLICIES / 'g1_velocity'}"], "demos": ["task=WalkGrab"],
          "pipeline": ["task=WalkGrab"]}.get(cli, ["task=Cartpole"])
  _fails(_cli(cli), [*argv, "device=cuda:0"], "device='cuda:0'", "no CUDA GPU")
  assert not any(tmp_path.iterdir())


def test_help_anywhere_on_the_line_prints_the_usage(capsys):
  for argv in (["task=Cartpole", "-h"], ["tsk=Cartpole", "--help"]):  # even after a bad argument
    with pytest.raises(SystemExit) as info:
      train_cli.main(argv)
    assert info.value.code == 0 and capsys.readouterr().out.startswith("coordex-train task=NAME")


def test_a_config_key_given_twice_keeps_the_last_value():
  """Scripts write `$BASE scene.num_envs=64`: overrides apply in order, as resume= appends them."""
  from coordex.cli.args import build_task_cfg, split_args

  opts, overrides = split_args(["task=Cartpole", "scene.num_envs=2", "scene.num_envs=4"], {"task": None})
  assert build_task_cfg(opts["task"], [*overrides, "device=cpu"]).scene.num_envs == 4


def test_from_a_shell_usage_errors_exit_2_and_runtime_errors_exit_1(tmp_path):
  import subprocess
  import sys

  def run(*argv):
    out = subprocess.run([sys.executable, "-m", "coordex.cli.eval", *argv], capture_output=True, text=True,
                         cwd=tmp_path)
    return out.returncode, out.stderr.strip().splitlines()

  code, lines = run(f"checkpoint={POLICIES / 'g1_velocity'}", "episodes=0")
  assert code == 2 and lines == ["error: episodes='0': must be at least 1"]
  code, lines = run("task=BodyTracking", f"commands.motion.motions={tmp_path / 'nope'}", "device=cpu")
  assert code == 2 and len(lines) == 1 and "no such reference-motion file" in lines[0]
  run_dir = tmp_path / "run"
  shutil.copytree(POLICIES / "g1_velocity", run_dir)
  (run_dir / "model_993.pt").write_bytes(b"not a checkpoint")
  code, lines = run(f"checkpoint={run_dir}", "episodes=1", "scene.num_envs=1", "device=cpu")
  assert code == 1 and lines[-1].startswith("error: ") and "not a readable checkpoint" in lines[-1]
  assert not any("Traceback" in line for line in lines)


def test_run_paths_without_a_checkpoint_or_run_file_and_zero_worlds_are_refused_by_name(tmp_path, monkeypatch):
  monkeypatch.chdir(tmp_path)
  empty, loose = tmp_path / "empty", tmp_path / "loose"
  empty.mkdir()
  loose.mkdir()
  shutil.copy(POLICIES / "g1_velocity" / "model_993.pt", loose)  # a checkpoint without its task.json
  _fails(eval_cli.main, [f"checkpoint={empty}"], "checkpoint=", "no model_<iteration>.pt checkpoint")
  _fails(eval_cli.main, [f"checkpoint={loose}"], "checkpoint=", "task.json is missing")
  _fails(train_cli.main, ["task=Cartpole", f"init={POLICIES.parent / 'priors' / 'hand_wuji_grasp' / 'prior'}"], "init=",
         "no model_<iteration>.pt checkpoint")
  _fails(eval_cli.main, ["task=Cartpole", "scene.num_envs=0", "device=cpu"], "scene.num_envs must be at least 1")
  _fails(train_cli.main, ["task=Cartpole", f"log_root={loose / 'model_993.pt' / 'sub'}"], "log_root=", "is a file")
  assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "loose"] and len(list(loose.iterdir())) == 1


def test_shipped_runs_are_named_from_anywhere_and_a_wrong_name_says_where_it_looked(tmp_path, monkeypatch):
  from coordex.cli.args import load_run

  monkeypatch.chdir(tmp_path)  # no policies/ here: the name is looked up under assets/
  checkpoint, info = load_run("init", "policies/g1_velocity")
  assert checkpoint == POLICIES / "g1_velocity" / "model_993.pt" and info["task"] == "G1Velocity"
  _fails(train_cli.main, ["task=Cartpole", "init=policies/no_such_policy"], "init=policies/no_such_policy",
         "under assets/")


def test_a_name_the_scene_lacks_and_weights_that_do_not_fit_leave_no_run_folder(tmp_path):
  """Joint names resolve when the env is built: a typo there is one line (exit 1), as is init= from a run of
  other sizes, and neither leaves a run folder behind for a later resume= to pick up."""
  _fails(train_cli.main, ["task=Cartpole", "actions.cart.joint_names=['slidr']", f"log_root={tmp_path}", "device=cpu"],
         "no joint of 'cartpole' matches ['slidr']", "'slider'")
  _fails(train_cli.main, ["task=Cartpole", f"init={POLICIES / 'g1_velocity'}", f"log_root={tmp_path}", "device=cpu"],
         "init=", "differ from this env's")
  assert not any(tmp_path.iterdir())


def test_a_run_that_cannot_load_its_weights_removes_its_new_folder(tmp_path):
  """Same sizes, other layers: found only when the weights load, after the run folder is made; it goes again."""
  from coordex.cli.args import build_task_cfg
  from coordex.train.runner import IncompatibleInit, train

  source = train(build_task_cfg("Cartpole", ["agent.max_iterations=1", "scene.num_envs=2", "device=cpu"]), [],
                 log_root=tmp_path / "source", export_onnx=False)
  cfg = build_task_cfg("Cartpole", ["agent.actor.hidden_dims=[8]", "scene.num_envs=2", "device=cpu"])
  with pytest.raises(IncompatibleInit, match="does not fit this run's actor and critic"):
    train(cfg, [], log_root=tmp_path / "runs", init=source)
  assert not any((tmp_path / "runs").rglob("*"))


@pytest.mark.parametrize("tool, argv, fragment", [
  ("learning_curve.py", ["OUT/nope.log", "OUT/c.png"], "nope.log is no file"),
  ("frame_strip.py", ["OUT/nope.mp4", "OUT/s.png"], "nope.mp4 is no file"),
  ("bench_scenes.py", ["--scenes", "kitchen"], "no scene kitchen; choose from walkgrab"),
  ("bench_scenes.py", ["--nworld", "0"], "world counts and steps of at least 1"),
  ("prebuild_cuda_kernels.py", ["--task", "Cartpole", "--out", "OUT/k.zip"], "give a .tar.xz file name"),
  ("prebuild_cuda_kernels.py", ["--task", "Cartpole", "--out", "OUT/k.tar.xz", "--arch", "70"], "75 (sm_75) and up"),
])
def test_the_tools_refuse_bad_input_with_a_usage_line(tmp_path, tool, argv, fragment):
  import subprocess
  import sys

  script = Path(__file__).resolve().parents[1] / "tools" / tool
  out = subprocess.run([sys.executable, str(script), *[a.replace("OUT", str(tmp_path)) for a in argv]],
                       capture_output=True, text=True)
  assert out.returncode == 2 and fragment in out.stderr and "Traceback" not in out.stderr, out.stderr
  assert not any(tmp_path.iterdir())


def test_a_failed_setup_removes_only_its_own_run_and_the_folders_it_left_empty(tmp_path):
  from coordex.train.runner import _removed_if_setup_fails

  for sibling in (False, True):
    root = tmp_path / f"sibling_{sibling}"
    run = root / "logs" / "exp" / "run"
    with pytest.raises(RuntimeError), _removed_if_setup_fails(run):
      run.mkdir(parents=True)
      (run / "task.json").write_text("{}")
      if sibling:  # another run starting in the same new experiment folder meanwhile
        (run.parent / "other").mkdir()
      raise RuntimeError("weights do not load")
    assert not run.exists()
    assert (run.parent / "other").is_dir() if sibling else not (root / "logs").exists()


def test_term_fields_of_a_term_named_like_a_range_are_not_ranges():
  from coordex.envs import make_task_cfg
  from coordex.train.overrides import apply_overrides

  cfg = apply_overrides(make_task_cfg("G1WujiVelocity"), ["rewards.target_out_of_range.stages=[2,1]"])
  assert cfg.rewards.target_out_of_range.stages == (2, 1)
