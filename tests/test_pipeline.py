"""coordex-pipeline: stages skip when their artifact validates, an unfinished training stage resumes
its own run, asking for more iterations continues a finished one, bad or mismatched artifacts are
refused by what is wrong, and the WalkGrab chain runs end to end on the CPU (preset=tiny)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from coordex.cli import pipeline as pipeline_cli
from coordex.motion.clip import load_clip
from coordex.train import pipeline as pl
from coordex.train.pipeline import EvalStage, Pipeline, PipelineCfg, PipelineError, TrainStage, apply_stage_settings

POLICIES = Path(__file__).resolve().parents[1] / "assets" / "policies"
_FAST = ("scene.num_envs=2", "agent.num_steps_per_env=4", "agent.max_iterations=100000")


def _cartpole() -> PipelineCfg:
  return PipelineCfg(stages=(
    TrainStage("policy", task="Cartpole", overrides=_FAST),
    EvalStage("eval", checkpoint="{policy}", episodes=2, overrides=("episode_length_s=0.2",)),
  ))


def _pipeline(cfg: PipelineCfg, root: Path, shipped: tuple[str, ...] = ()) -> Pipeline:
  return Pipeline(cfg, root, "Cartpole", pipeline_cli._task_cfg_factory("cpu"), shipped=shipped, device="cpu")


def test_a_stage_out_of_time_resumes_its_own_run_and_finished_stages_are_skipped(tmp_path, monkeypatch):
  first = _pipeline(_cartpole(), tmp_path)
  assert first.run(max_minutes=0.03) is False  # the budget ends inside the training stage
  rec = first.records["policy"]
  assert rec.state == "running" and rec.iterations > 0 and first.records["eval"].state == "pending"
  run, done = rec.artifact, rec.iterations

  again = _pipeline(_cartpole(), tmp_path)  # a new invocation reads the state file
  assert again.run(max_minutes=0.03) is False
  assert again.records["policy"].artifact == run and again.records["policy"].iterations > done
  assert len(list((tmp_path / "policy").glob("*/*/task.json"))) == 1  # resumed, not restarted

  target = again.records["policy"].iterations + 2
  cfg = apply_stage_settings(_cartpole(), [f"policy.agent.max_iterations={target}"])
  finish = _pipeline(cfg, tmp_path)
  assert finish.run() is True
  assert finish.records["policy"].iterations == target and finish.records["policy"].state == "done"
  result = json.loads(Path(finish.records["eval"].artifact).read_text())
  assert result["episodes"] >= 2 and finish.records["policy"].minutes > 0.0

  def must_not_train(*args, **kwargs):
    raise AssertionError("a finished stage must be skipped")

  import coordex.train.runner

  monkeypatch.setattr(coordex.train.runner, "train", must_not_train)
  skipped = _pipeline(apply_stage_settings(_cartpole(), [f"policy.agent.max_iterations={target}"]), tmp_path)
  assert skipped.run() is True
  assert [r["state"] for r in skipped.table()] == ["done", "done"]
  # Asking for more iterations later continues the finished run rather than starting over.
  monkeypatch.undo()
  more = _pipeline(apply_stage_settings(_cartpole(), [f"policy.agent.max_iterations={target + 1}"]), tmp_path)
  assert more.run() is True and more.records["policy"].iterations == target + 1
  assert more.records["policy"].artifact == run
  evaluated = json.loads(Path(more.records["eval"].artifact).read_text())["checkpoint"]
  assert evaluated.endswith(f"model_{target}.pt")  # the evaluation followed its input's new iterations

  # Other settings: the stage trains again from scratch, in a run of its own, and the evaluation after it.
  changed = apply_stage_settings(_cartpole(), ["policy.agent.max_iterations=2", "policy.agent.num_steps_per_env=8"])
  rerun = _pipeline(changed, tmp_path)
  assert rerun.run() is True
  assert rerun.records["policy"].artifact != run and rerun.records["policy"].iterations == 2
  assert json.loads(Path(rerun.records["eval"].artifact).read_text())["checkpoint"].startswith(
    rerun.records["policy"].artifact)


def test_a_stage_that_was_shipped_trains_in_the_pipeline_folder_not_in_assets(tmp_path):
  cfg = PipelineCfg(stages=(TrainStage("policy", task="Cartpole", shipped="policies/g1_velocity"),))
  state = {"task": "Cartpole", "stages": {"policy": {"state": "shipped", "artifact": str(POLICIES / "g1_velocity"),
                                                     "minutes": 0.0, "iterations": None, "metric": ""}}}
  tmp_path.mkdir(exist_ok=True)
  (tmp_path / pl.STATE_FILE).write_text(json.dumps(state))
  before = sorted(p.name for p in (POLICIES / "g1_velocity").iterdir())
  apply_stage_settings(cfg, [f"policy.{o}" for o in ("scene.num_envs=2", "agent.num_steps_per_env=4",
                                                     "agent.max_iterations=1")])
  p = _pipeline(cfg, tmp_path)
  assert p.run() is True
  assert Path(p.records["policy"].artifact).is_relative_to(tmp_path)
  assert sorted(q.name for q in (POLICIES / "g1_velocity").iterdir()) == before


def test_bad_or_mismatched_artifacts_and_settings_are_refused_by_what_is_wrong(tmp_path):
  # A run folder of another task recorded as the stage's artifact.
  other = tmp_path / "elsewhere" / "run"
  other.mkdir(parents=True)
  (other / "task.json").write_text(json.dumps({"task": "G1Velocity", "overrides": []}))
  (other / "model_0.pt").write_bytes(b"")
  state = {"task": "Cartpole", "stages": {"policy": {"state": "done", "artifact": str(other), "minutes": 0.0,
                                                     "iterations": 1, "metric": ""}}}
  (tmp_path / pl.STATE_FILE).write_text(json.dumps(state))
  with pytest.raises(PipelineError, match=r"a run of task 'G1Velocity', but the stage trains 'Cartpole'"):
    _pipeline(_cartpole(), tmp_path).run()
  # A state file of another task's pipeline, and one that is not a state file.
  (tmp_path / pl.STATE_FILE).write_text(json.dumps({**state, "task": "WalkGrab"}))
  with pytest.raises(PipelineError, match="a pipeline of task 'WalkGrab', not 'Cartpole'"):
    _pipeline(_cartpole(), tmp_path)
  (tmp_path / pl.STATE_FILE).write_text("{")
  with pytest.raises(PipelineError, match="not a pipeline state file"):
    _pipeline(_cartpole(), tmp_path)
  # A shipped artifact that is not what the stage makes; a stage with nothing shipped.
  cfg = PipelineCfg(stages=(TrainStage("policy", task="Cartpole", shipped="policies/g1_velocity"),))
  with pytest.raises(PipelineError, match="a run of task 'G1Velocity'"):
    _pipeline(cfg, tmp_path / "fresh", shipped=("policy",)).run()
  with pytest.raises(PipelineError, match=r"have no shipped artifact"):
    _pipeline(_cartpole(), tmp_path / "fresh", shipped=("policy",))
  # Stage settings that name no stage or no setting.
  with pytest.raises(PipelineError, match="no stage 'teacher'"):
    apply_stage_settings(_cartpole(), ["teacher.scene.num_envs=2"])
  with pytest.raises(PipelineError, match=r"<stage>\.<key>=<value>"):
    apply_stage_settings(_cartpole(), ["policy=3"])
  # init= of a training stage: a folder without a checkpoint is refused before any stage runs; none clears it.
  with pytest.raises(PipelineError, match=r"stage 'policy': init=policies/nothing_here: no model_<iteration>\.pt"):
    pl.check_stage_settings(apply_stage_settings(_cartpole(), ["policy.init=policies/nothing_here"]))
  assert apply_stage_settings(_cartpole(), ["policy.init=policies/g1_velocity"]).stage("policy").init == \
    "policies/g1_velocity"
  cfg = PipelineCfg(stages=(TrainStage("policy", task="Cartpole", init="policies/g1_velocity"),))
  assert apply_stage_settings(cfg, ["policy.init=none"]).stage("policy").init is None


def test_a_stage_that_needs_an_unfinished_stage_says_which(tmp_path):
  cfg = PipelineCfg(stages=(EvalStage("eval", checkpoint="{policy}"), TrainStage("policy", task="Cartpole")))
  with pytest.raises(PipelineError, match="stage 'eval' needs stage 'policy', which has no finished artifact"):
    _pipeline(cfg, tmp_path).run()


def test_the_walkgrab_pipeline_runs_end_to_end_on_the_cpu(tmp_path, capsys):
  root = tmp_path / "walkgrab"
  pipeline_cli.main(["task=WalkGrab", "preset=tiny", f"root={root}", "device=cpu"])
  table = json.loads((root / "stages.json").read_text())
  states = {r["stage"]: r["state"] for r in table}
  assert states == {"leg_controller": "shipped", "demos": "shipped", "hand_library": "done", "body_teacher": "done",
                    "hand_teacher": "done", "body_prior": "done", "hand_prior": "done", "walkgrab": "done",
                    "eval": "done"}
  walkgrab = json.loads((Path(next(r["artifact"] for r in table if r["stage"] == "walkgrab")) / "task.json").read_text())
  body_prior = next(r["artifact"] for r in table if r["stage"] == "body_prior")
  assert f"actions.body.prior={body_prior}/prior" in walkgrab["overrides"]
  # The hand stages close on the demonstrations' bottle: a library that keeps it, the grasp teacher from
  # the shipped grasp teacher's weights, and the grasp prior WalkGrab then runs on.
  artifacts = {r["stage"]: Path(r["artifact"]) for r in table}
  assert json.loads((artifacts["hand_library"] / "library.json").read_text())["objects"] == ["bottle"]
  teacher = json.loads((artifacts["hand_teacher"] / "task.json").read_text())
  assert teacher["task"] == "HandGraspTracking" and teacher["init"]["checkpoint"].startswith(
    "assets/policies/hand_grasp_tracking_wuji/model_")
  assert json.loads((artifacts["hand_prior"] / "task.json").read_text())["task"] == "HandGraspPrior"
  assert f"actions.hand.prior={artifacts['hand_prior']}/prior" in walkgrab["overrides"]
  assert "eval" in capsys.readouterr().out
  with pytest.raises(SystemExit, match="preset='huge'"):
    pipeline_cli.main(["task=WalkGrab", "preset=huge", f"root={root}"])
  with pytest.raises(SystemExit, match="max_minutes"):
    pipeline_cli.main(["task=WalkGrab", "max_minutes=0", f"root={root}"])


@pytest.mark.parametrize("task, stage", [("WalkPickTurn", "walkpickturn"), ("OpenFridge", "openfridge")])
def test_the_other_tasks_pipelines_train_their_own_stages_and_end_in_their_task(task, stage, tmp_path):
  root = tmp_path / stage
  pipeline_cli.main([f"task={task}", "preset=tiny", "shipped=all", f"root={root}", "device=cpu"])
  table = json.loads((root / "stages.json").read_text())
  states = {r["stage"]: r["state"] for r in table}
  artifacts = {r["stage"]: r["artifact"] for r in table}
  # Their body teacher starts from the shipped WalkGrab teacher's actor, and its run says so.
  started_from = json.loads((Path(artifacts["body_teacher"]) / "task.json").read_text())["init"]
  assert started_from["task"] == "BodyTracking"
  assert started_from["checkpoint"].startswith("assets/policies/body_tracking_walkgrab/model_")
  # No free-space hand stage is shipped: theirs train, the teacher from the shipped grasp teacher's weights.
  assert states["hand_teacher"] == states["hand_prior"] == "done"
  teacher = json.loads((Path(artifacts["hand_teacher"]) / "task.json").read_text())
  assert teacher["task"] == "HandTracking"
  assert teacher["init"]["checkpoint"].startswith("assets/policies/hand_grasp_tracking_wuji/model_")
  assert [r["stage"] for r in table][-2:] == [stage, "eval"]
  assert states[stage] == states["eval"] == "done"
  # Its own demonstrations; its body teacher and prior are not shipped, so they train.
  assert Path(artifacts["demos"]).name == task.lower()
  assert states["body_teacher"] == states["body_prior"] == "done"
  run = Path(next(r["artifact"] for r in table if r["stage"] == stage))
  assert json.loads((run / "task.json").read_text())["task"] == task


def test_the_walkgrab_dex3_pipeline_trains_the_dex3_hand_stages_and_its_policy_exports_a_replayable_trajectory(tmp_path):
  """The Dex3-1 chain on the shipped body prior; then the hardware-replay export of its (tiny) policy: the 29
  body joints and the 7 Dex3-1 joints, which native MuJoCo replays open loop on the G1 + Dex3-1."""
  root = tmp_path / "walkgrab_dex3"
  pipeline_cli.main(["task=WalkGrabDex3", "preset=tiny", f"root={root}", "device=cpu",
                     "shipped=leg_controller,demos,hand_demos,body_teacher,body_prior"])
  table = {r["stage"]: r for r in json.loads((root / "stages.json").read_text())}
  assert {s: r["state"] for s, r in table.items()} == {
    "leg_controller": "shipped", "demos": "shipped", "hand_demos": "shipped", "hand_library": "done",
    "body_teacher": "shipped", "hand_teacher": "done", "body_prior": "shipped", "hand_prior": "done",
    "walkgrab_dex3": "done", "eval": "done"}
  assert table["demos"]["artifact"].endswith("demos/walkgrab")
  assert table["hand_demos"]["artifact"].endswith("demos/walkgrab_dex3")
  library = json.loads((Path(table["hand_library"]["artifact"]) / "library.json").read_text())
  assert library["hand"] == "dex3" and library["objects"] == ["bottle"]
  teacher = json.loads((Path(table["hand_teacher"]["artifact"]) / "task.json").read_text())
  assert teacher["task"] == "HandGraspTrackingDex3"
  # The hand library comes from the G1 + Dex3-1 recordings, not retargeted from the WUJI ones.
  first = load_clip(Path(table["hand_library"]["artifact"]) / "hand_000.npz", fps=60)
  assert first.meta["source"].startswith("walkgrabdex3_") and "fingers_retargeted_from" not in first.meta
  task = json.loads((Path(table["walkgrab_dex3"]["artifact"]) / "task.json").read_text())
  assert task["task"] == "WalkGrabDex3"
  assert f"actions.hand.prior={table['hand_prior']['artifact']}/prior" in task["overrides"]
  prior = json.loads((Path(table["hand_prior"]["artifact"]) / "prior" / "prior.json").read_text())
  assert prior["latent_dim"] == 12

  import numpy as np

  from coordex.cli import play as play_cli
  from coordex.envs import ManagerBasedRlEnv, make_task_cfg
  from coordex.train.overrides import apply_overrides
  from coordex.train.trajectory import load_trajectory, native_model, replay_open_loop
  from coordex_tasks.robots import DEX3, G1_JOINT_NAMES

  out = tmp_path / "walkgrab_dex3.npz"
  play_cli.main([f"checkpoint={table['walkgrab_dex3']['artifact']}", "steps=60", f"export={out}", "device=cpu"])
  traj = load_trajectory(out)
  assert traj.joint_names == [*G1_JOINT_NAMES, *DEX3.joint_names] and traj.target.shape == (60, 36)
  env = ManagerBasedRlEnv(apply_overrides(make_task_cfg("WalkGrabDex3"), [*task["overrides"], "scene.num_envs=1",
                                                                           "device=cpu"]))
  replayed = replay_open_loop(traj, native_model(env, 0))
  assert np.abs(replayed - traj.measured).max() < 1e-3  # 1 s open loop (measured: under 1e-5 rad)
  assert np.abs(np.diff(traj.measured, axis=0)).max() > 1e-3  # the joints moved


def test_the_hand_library_takes_recorded_or_commanded_fingers_and_refuses_others():
  from coordex_tasks.pipelines import walkgrab_pipeline

  cfg = apply_stage_settings(walkgrab_pipeline(), ["hand_library.fingers=commanded"])
  assert cfg.stage("hand_library").fingers == "commanded"
  with pytest.raises(PipelineError, match=r"hand_library.fingers is one of recorded, commanded"):
    apply_stage_settings(walkgrab_pipeline(), ["hand_library.fingers=measured"])


def test_the_shipped_grasp_teacher_and_prior_stand_in_for_the_hand_stages(tmp_path):
  root = tmp_path / "walkgrab"
  pipeline_cli.main(["task=WalkGrab", "preset=tiny", f"root={root}", "device=cpu", "shipped=all"])
  table = {r["stage"]: r for r in json.loads((root / "stages.json").read_text())}
  assert table["hand_teacher"]["state"] == table["hand_prior"]["state"] == "shipped"
  assert table["hand_teacher"]["artifact"].endswith("assets/policies/hand_grasp_tracking_wuji")
  assert table["hand_prior"]["artifact"].endswith("assets/priors/hand_wuji_grasp")
  assert table["walkgrab"]["state"] == table["eval"]["state"] == "done"
  walkgrab = json.loads((Path(table["walkgrab"]["artifact"]) / "task.json").read_text())
  assert f"actions.hand.prior={table['hand_prior']['artifact']}/prior" in walkgrab["overrides"]


@pytest.mark.parametrize("task, teacher, prior, start", [
  ("WalkGrab", "HandTracking", "HandPrior", "policies/hand_grasp_tracking_wuji"),
  ("WalkGrabDex3", "HandTrackingDex3", "HandPriorDex3", "policies/hand_grasp_tracking_dex3")])
def test_the_free_hand_preset_puts_the_free_space_hand_stages_back(task, teacher, prior, start):
  from coordex.train.pipeline import make_pipeline

  grasp = make_pipeline(task)
  assert grasp.stage("hand_library").objects is True and grasp.stage("hand_teacher").task.startswith("HandGrasp")
  assert grasp.stage("hand_teacher").init == grasp.stage("hand_teacher").shipped == start
  free = make_pipeline(task)
  apply_stage_settings(free, [f"{stage}.{item}" for stage, items in free.presets["free_hand"].items() for item in items])
  # Both kinds of hand teacher start from the shipped grasp teacher; no free-space stand-in is shipped.
  assert free.stage("hand_library").objects is False and free.stage("hand_teacher").init == start
  assert (free.stage("hand_teacher").task, free.stage("hand_teacher").shipped) == (teacher, None)
  assert (free.stage("hand_prior").task, free.stage("hand_prior").shipped) == (prior, None)
  # The other stages are untouched.
  assert [s.name for s in free.stages] == [s.name for s in grasp.stages]
  assert free.stage("body_teacher") == grasp.stage("body_teacher")


def test_stage_tasks_and_switches_are_checked(tmp_path):
  from coordex_tasks.pipelines import walkgrab_pipeline

  cfg = apply_stage_settings(walkgrab_pipeline(), ["hand_library.objects=false", "hand_teacher.task=HandTracking"])
  assert cfg.stage("hand_library").objects is False and cfg.stage("hand_teacher").task == "HandTracking"
  # The grasp teacher stood in for HandGraspTracking, not for the task the stage now trains; shipped= sets one.
  assert cfg.stage("hand_teacher").shipped is None and cfg.stage("body_teacher").shipped is not None
  cfg = apply_stage_settings(walkgrab_pipeline(), ["hand_teacher.task=HandGraspTracking", "hand_prior.shipped=none",
                                                   "body_prior.shipped=priors/body_walkgrab"])
  assert cfg.stage("hand_teacher").shipped == "policies/hand_grasp_tracking_wuji"
  assert cfg.stage("hand_prior").shipped is None and cfg.stage("body_prior").shipped == "priors/body_walkgrab"
  with pytest.raises(PipelineError, match=r"have no shipped artifact"):
    _pipeline(apply_stage_settings(walkgrab_pipeline(), ["hand_prior.task=HandPrior"]), tmp_path,
              shipped=("hand_prior",))
  with pytest.raises(PipelineError, match=r"hand_teacher.shipped takes a shipped run"):
    apply_stage_settings(walkgrab_pipeline(), ["hand_teacher.shipped="])
  with pytest.raises(PipelineError, match=r"hand_library.objects is true or false"):
    apply_stage_settings(walkgrab_pipeline(), ["hand_library.objects=yes"])
  with pytest.raises(PipelineError, match=r"no registered task 'HandGrab'"):
    apply_stage_settings(walkgrab_pipeline(), ["hand_teacher.task=HandGrab"])
