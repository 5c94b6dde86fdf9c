"""`key=value` overrides of the Cartpole config: parsing, type checks, error messages, revalidation."""

from __future__ import annotations

import copy
import re

import pytest

from coordex.envs import make_task_cfg
from coordex.train.overrides import OverrideError, apply_overrides, parse_assignment


@pytest.fixture
def cfg():
  return make_task_cfg("Cartpole")


def test_numbers(cfg):
  out = apply_overrides(cfg, ["scene.num_envs=8", "sim.timestep=0.005", "agent.algorithm.learning_rate=3e-4"])
  assert out.scene.num_envs == 8 and type(out.scene.num_envs) is int
  assert out.sim.timestep == 0.005
  assert out.agent.algorithm.learning_rate == 3e-4


def test_int_widened_to_float_field(cfg):
  out = apply_overrides(cfg, ["episode_length_s=3", "rewards.alive.weight=2"])
  assert out.episode_length_s == 3.0 and type(out.episode_length_s) is float
  assert out.rewards.alive.weight == 2.0 and type(out.rewards.alive.weight) is float


@pytest.mark.parametrize("text, expected", [("false", False), ("False", False), ("true", True), ("TRUE", True)])
def test_bools(cfg, text, expected):
  out = apply_overrides(cfg, [f"sim.use_graph={text}", f"observations.actor.enable_corruption={text}"])
  assert out.sim.use_graph is expected
  assert out.observations.actor.enable_corruption is expected


def test_strings(cfg):
  out = apply_overrides(cfg, ["sim.solver=cg", "device=cuda:0", "agent.experiment_name='my run'", "agent.run_name=123"])
  assert out.sim.solver == "cg"
  assert out.device == "cuda:0"  # a bare word that is no Python literal stays a string
  assert out.agent.experiment_name == "my run"
  assert out.agent.run_name == "123"  # a number given to a str field means its text


def test_lists_become_tuples(cfg):
  out = apply_overrides(
    cfg, ["agent.actor.hidden_dims=[64,64]", "actions.cart.clip=[-1,1]", "sim.per_world_fields=['geom_friction']"]
  )
  assert out.agent.actor.hidden_dims == (64, 64)
  assert out.actions.cart.clip == (-1.0, 1.0)
  assert all(type(v) is float for v in out.actions.cart.clip)
  assert out.sim.per_world_fields == ("geom_friction",)


@pytest.mark.parametrize("text", ["None", "none", "null"])
def test_none_for_optional_fields(cfg, text):
  cfg.sim.nconmax = 100
  out = apply_overrides(cfg, [f"sim.nconmax={text}", f"actions.cart.clip={text}"])
  assert out.sim.nconmax is None
  assert out.actions.cart.clip is None


def test_none_rejected_for_required_field(cfg):
  with pytest.raises(OverrideError, match="scene.num_envs"):
    apply_overrides(cfg, ["scene.num_envs=None"])


def test_nested_dict_params(cfg):
  out = apply_overrides(
    cfg, ["events.reset_joints.params.position_range=(-0.1,0.1)", "rewards.pole_upright.params.target=1"]
  )
  assert out.events.reset_joints.params["position_range"] == (-0.1, 0.1)
  assert out.events.reset_joints.params["velocity_range"] == (-0.1, 0.1), "other params are kept"
  assert out.rewards.pole_upright.params["target"] == 1.0 and type(out.rewards.pole_upright.params["target"]) is float


def test_fields_of_nested_term_configs(cfg):
  out = apply_overrides(cfg, ["observations.actor.joint_pos.noise.std=0.2", "observations.actor.joint_vel.noise=None"])
  assert out.observations.actor.joint_pos.noise.std == 0.2
  assert out.observations.actor.joint_vel.noise is None


def test_later_assignment_wins(cfg):
  assert apply_overrides(cfg, ["scene.num_envs=8", "scene.num_envs=2"]).scene.num_envs == 2


def test_value_may_contain_equals_sign(cfg):
  assert apply_overrides(cfg, ["agent.run_name=a=b"]).agent.run_name == "a=b"


# --------------------------------------------------------------------------------------------------
# errors


def test_unknown_key_lists_valid_keys(cfg):
  with pytest.raises(OverrideError, match=r"unknown key 'scene.num_env'") as err:
    apply_overrides(cfg, ["scene.num_env=4"])
  for key in ("num_envs", "entities", "ground"):
    assert key in str(err.value)


def test_unknown_top_level_key_lists_valid_keys(cfg):
  with pytest.raises(OverrideError, match="'foo'") as err:
    apply_overrides(cfg, ["foo=1"])
  assert "episode_length_s" in str(err.value) and "scene" in str(err.value)


def test_unknown_group_on_the_path(cfg):
  with pytest.raises(OverrideError, match=r"unknown key 'simm'.*'sim'"):
    apply_overrides(cfg, ["simm.timestep=0.1"])


def test_unknown_dict_param_lists_valid_params(cfg):
  with pytest.raises(OverrideError, match="position_range") as err:
    apply_overrides(cfg, ["events.reset_joints.params.nope=1"])
  assert "nope" in str(err.value)


@pytest.mark.parametrize(
  "text, match",
  [
    ("scene.num_envs=abc", "expected an integer"),
    ("scene.num_envs=4.5", "expected an integer"),
    ("scene.num_envs=true", "expected an integer"),
    ("sim.use_graph=1", "expected true or false"),
    ("sim.timestep=fast", "expected a number"),
    ("sim.timestep=True", "expected a number"),
    ("agent.actor.hidden_dims=64", "expected a tuple"),
    ("agent.actor.hidden_dims=[64,'x']", "expected an integer"),
    ("scene.ground_friction=[1,2]", "expected 3 values"),
    ("actions.cart.clip=[1,2,3]", r"does not fit tuple\[float, float\] \| None"),
    ("actions.cart.scale=[1]", "does not fit"),
  ],
)
def test_wrong_type(cfg, text, match):
  with pytest.raises(OverrideError, match=match):
    apply_overrides(cfg, [text])


@pytest.mark.parametrize("text", ["sim=3", "agent.algorithm=1", "observations.actor=None", "scene.entities.cartpole=1"])
def test_setting_a_whole_group_is_refused(cfg, text):
  with pytest.raises(OverrideError, match="config group"):
    apply_overrides(cfg, [text])


def test_descending_into_disabled_group(cfg):
  assert cfg.commands is None
  with pytest.raises(OverrideError, match=r"'commands' is disabled \(None\)"):
    apply_overrides(cfg, ["commands.base_velocity.resampling_time_range=[1,2]"])


@pytest.mark.parametrize(
  "text, match",
  [("sim.timestep.value=1", "its parent is a float, not a config"), ("sim.timestep.a.b=1", "cannot be descended")],
)
def test_descending_into_a_plain_value(cfg, text, match):
  with pytest.raises(OverrideError, match=match):
    apply_overrides(cfg, [text])


@pytest.mark.parametrize(
  "text, match",
  [
    ("sim.timestep=-1", "sim.timestep must be positive"),
    ("sim.solver=foo", r"sim.solver='foo' is not supported"),
    ("decimation=0", "decimation must be >= 1"),
    ("events.reset_joints.mode=sometimes", "sometimes"),
  ],
)
def test_post_init_validation_is_rerun(cfg, text, match):
  with pytest.raises(ValueError, match=match):
    apply_overrides(cfg, [text])


@pytest.mark.parametrize("text", ["scene.num_envs", "=3"])
def test_malformed_assignment(text):
  with pytest.raises(OverrideError, match="key=value|empty key"):
    parse_assignment(text)


def test_failed_override_leaves_cfg_unchanged(cfg):
  before = copy.deepcopy(cfg)
  with pytest.raises(ValueError):
    apply_overrides(cfg, ["scene.num_envs=8", "events.reset_joints.params.position_range=(0,1)", "sim.timestep=-1"])
  assert cfg == before
  assert cfg.scene.num_envs == 64
  assert cfg.events.reset_joints.params["position_range"] == (-0.15, 0.15)


def test_successful_override_returns_a_copy(cfg):
  out = apply_overrides(cfg, ["scene.num_envs=8", "events.reset_joints.params.position_range=(0,1)"])
  assert out is not cfg
  assert type(out) is type(cfg)
  assert cfg.scene.num_envs == 64
  assert cfg.events.reset_joints.params["position_range"] == (-0.15, 0.15)
  assert out.events.reset_joints.params["position_range"] == (0, 1)


def test_code_fields_take_an_importable_name(cfg):
  from coordex.mdp.rewards import is_terminated

  out = apply_overrides(cfg, ["rewards.alive.func=coordex.mdp.rewards:is_terminated"])
  assert out.rewards.alive.func is is_terminated


# A bare word given for a term's code (func, cls) used to be stored as a string and only failed as a
# TypeError deep inside env construction.
@pytest.mark.parametrize(
  "text", ["rewards.alive.func=foo", "actions.cart.cls=foo", "actions.cart.cls=coordex.mdp.rewards:is_alive"]
)
def test_code_fields_reject_plain_values(cfg, text):
  with pytest.raises(OverrideError, match=re.escape(text.split("=")[0])):
    apply_overrides(cfg, [text])


# Term collections a task does not redeclare (commands, curriculum on Cartpole) keep the base
# annotation `object`; a plain value there must be refused, not fail later inside a manager.
@pytest.mark.parametrize("text", ["commands=5", "curriculum=[1]"])
def test_term_collection_rejects_plain_values(cfg, text):
  with pytest.raises(OverrideError, match=text.split("=")[0]):
    apply_overrides(cfg, [text])


def test_none_disables_a_term(cfg):
  out = apply_overrides(cfg, ["events.reset_joints=None", "rewards.cart_vel=None"])
  assert out.events.reset_joints is None and out.rewards.cart_vel is None
  assert out.rewards.alive is not None


# A dict param is checked against the type of its current value; tuple params take the list syntax
# every other tuple field accepts.
def test_dict_param_accepts_list_for_tuple(cfg):
  out = apply_overrides(cfg, ["events.reset_joints.params.position_range=[-0.1,0.1]"])
  assert out.events.reset_joints.params["position_range"] == (-0.1, 0.1)


def test_string_fields_keep_the_text_as_typed(cfg):
  out = apply_overrides(cfg, ["agent.run_name=1e3", "agent.experiment_name=0x10"])
  assert out.agent.run_name == "1e3" and out.agent.experiment_name == "0x10"


@pytest.mark.parametrize("text", ["actions.cart.clip=[1,-1]", "observations.actor.joint_pos.clip=[2,1]"])
def test_reversed_clip_ranges_are_refused(cfg, text):
  with pytest.raises(ValueError, match="low > high"):
    apply_overrides(cfg, [text])


def test_run_files_keep_one_override_per_key_and_no_machine_choice():
  from coordex.train.overrides import task_overrides

  kept = task_overrides(["device=cuda:0", "seed=1", "scene.num_envs=64", "seed=7", "device=cuda:1"])
  assert kept == ["scene.num_envs=64", "seed=7"]


def test_unknown_keys_suggest_the_valid_one():
  from coordex.envs import make_task_cfg
  from coordex.train.overrides import OverrideError, apply_overrides

  cfg = make_task_cfg("Cartpole")
  for typed, meant in [("num_envs=8", "scene.num_envs"), ("scene.num_env=8", "scene.num_envs"),
                       ("agent.max_iteration=8", "agent.max_iterations")]:
    with pytest.raises(OverrideError, match=f"did you mean '{meant}'"):
      apply_overrides(cfg, [typed])
  with pytest.raises(OverrideError) as info:
    apply_overrides(cfg, ["zzzz=1"])
  assert "did you mean" not in str(info.value)
