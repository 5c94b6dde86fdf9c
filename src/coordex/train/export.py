"""Deployable ONNX export: one self-contained file, any batch size, and what a robot-side runner needs.

`policy.onnx` maps the actor's observation vector (its groups concatenated, in order) to its actions,
normalization included; a policy acting through frozen latent priors maps them on to joint targets,
its priors inside (coordex.train.latent_export). Its metadata entry `coordex` is JSON:

    task, control_rate_hz
    observation   the actor's groups in order, each term's name, width and history length
                  (a history term's width covers all its frames, oldest first)
    actions       each action term that takes a slice of the policy output, in order: its width and
                  kind; a joint-position term adds its joints (the entity's order), scale, offset
                  (the default joint positions), clip and delay; a latent term its prior's joints,
                  latent size, action scale, default pose, residual scale, EMA, and the names of
                  its `target_output` and `decoded_output`
    actuators     every actuated joint of the robot: PD stiffness, damping and effort limit
    computed_groups   (latent policies) the prior-mean groups the graph computes itself, so
                  `observation` lists only the groups the runner gives

The legacy TorchScript exporter writes the weights into the file itself (the dynamo exporter puts
them in a separate policy.onnx.data), with the batch dimension left free.

A weight matrix that is exactly int8 times one float32 scale per row (a compact checkpoint's, see
coordex.train.compact) is stored that way, int8 with its scales behind a DequantizeLinear node:
the same weights to the last bit in a quarter of the room (the hand teacher's file goes from 3.4 to
0.87 MB). Any other matrix stays float32. DequantizeLinear with per-row scales needs opset 19 in
onnx's reference evaluator, hence the opset.
"""

from __future__ import annotations

import inspect
import json
import warnings
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import torch

from coordex.mdp.actions import JointPositionAction
from coordex.mdp.latent_action import LatentPriorAction

META_KEY = "coordex"


def policy_metadata(env: Any, task: str, actor_groups: list[str]) -> dict[str, Any]:
  obs = []
  for group in actor_groups:
    terms = env.observation_manager.groups[group]
    dims = env.observation_manager.term_dims[group]
    obs.append({"group": group, "terms": [
      {"name": t.name, "width": int(dims[t.name]), "history": int(t.cfg.history_length)} for t in terms]})
  actions = []
  for name, term in env.action_manager.terms.items():
    if term.action_dim == 0:
      continue
    entry: dict[str, Any] = {"term": name, "kind": type(term).__name__, "width": int(term.action_dim)}
    if isinstance(term, JointPositionAction):
      offset = term._entity.nominal_joint_pos[term.joint_index] if term.cfg.use_default_offset else \
        torch.zeros(len(term.joint_names))
      entry.update(joint_names=list(term.joint_names), scale=term.scale.tolist(), offset=offset.tolist(),
                   clip=list(term.cfg.clip) if term.cfg.clip is not None else None,
                   clip_to_joint_range=bool(term.cfg.clip_to_joint_range), delay_steps=list(term.cfg.delay_steps))
    elif isinstance(term, LatentPriorAction):
      spec = term.prior.spec
      entry.update(latent_dim=spec.latent_dim, joint_names=list(spec.joint_names), action_scale=spec.action_scale,
                   default_joint_pos=spec.default_joint_pos, residual_scale=term.cfg.residual_scale, ema=term.cfg.ema)
    actions.append(entry)
  return {"task": task, "control_rate_hz": round(1.0 / env.step_dt, 6), "observation": obs, "actions": actions,
          "actuators": _actuators(env.scene.mj_model)}


def _actuators(model: mujoco.MjModel) -> list[dict[str, Any]]:
  out = []
  for i in range(model.nu):
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i)
    limited = bool(model.actuator_forcelimited[i])
    out.append({"name": name, "stiffness": float(model.actuator_gainprm[i, 0]),
                "damping": float(-model.actuator_biasprm[i, 2]),
                "effort_limit": float(model.actuator_forcerange[i, 1]) if limited else None})
  return out


def onnx_module(policy: torch.nn.Module) -> torch.nn.Module:
  """The policy's exportable form (its `as_onnx()`) on the cpu, in eval mode. rsl-rl 5.5.1's MLPModel
  requires a `verbose` argument that 5.5.2's does not take."""
  takes_verbose = "verbose" in inspect.signature(policy.as_onnx).parameters
  module = policy.as_onnx(verbose=False) if takes_verbose else policy.as_onnx()
  return module.to("cpu").eval()


def export_onnx(policy: torch.nn.Module, path: str | Path, metadata: dict[str, Any]) -> Path:
  """Write an rsl-rl model's ONNX form (its `as_onnx()`) to `path`, self-contained, with metadata."""
  import onnx

  path = Path(path)
  path.parent.mkdir(parents=True, exist_ok=True)
  module = onnx_module(policy)
  names_in, names_out = list(module.input_names), list(module.output_names)
  tmp = path.with_name(path.stem + ".tmp.onnx")
  with warnings.catch_warnings():
    # The TorchScript exporter announces its deprecation on every call; it is chosen on purpose (above).
    warnings.simplefilter("ignore", DeprecationWarning)
    torch.onnx.export(module, module.get_dummy_inputs(), str(tmp), dynamo=False, opset_version=19,
                      input_names=names_in, output_names=names_out,
                      dynamic_axes={n: {0: "batch"} for n in (*names_in, *names_out)})
  model = onnx.load(str(tmp))
  _store_int8_weights(model)
  entry = model.metadata_props.add()
  entry.key, entry.value = META_KEY, json.dumps(metadata)
  onnx.save_model(model, str(path), save_as_external_data=False)
  tmp.unlink()
  return path


def _exact_int8(weight: np.ndarray) -> tuple[np.ndarray, np.ndarray, int] | None:
  """(int8 values, float32 scales, axis) with values * scales == weight exactly (per row of `axis` 0, or
  per column), or None where no such form exists. The scale that made a row is max |row| / 127, as
  rounded then; recomputing it may land one float step beside it, so both neighbours are tried too."""
  for axis in (0, 1):
    rows = weight if axis == 0 else weight.T
    base = (np.abs(rows).max(axis=1) / np.float32(127.0)).astype(np.float32)
    base[base == 0] = np.float32(1.0)  # an all-zero row: any scale will do
    scale, values, exact = base.copy(), np.zeros(rows.shape), np.zeros(len(rows), bool)
    for trial in (base, np.nextafter(base, np.float32(np.inf)), np.nextafter(base, np.float32(-np.inf))):
      candidate = np.rint(rows / trial[:, None])
      fits = (np.abs(candidate) <= 127).all(axis=1) & (candidate.astype(np.float32) * trial[:, None] == rows).all(axis=1)
      new = fits & ~exact
      scale[new], values[new] = trial[new], candidate[new]
      exact |= fits
    if exact.all():
      values = values.astype(np.int8)
      return (values if axis == 0 else values.T.copy()), scale, axis
  return None


def _store_int8_weights(model: Any) -> None:
  """Replace each float32 weight matrix that is exactly int8 times per-row scales by that form."""
  from onnx import TensorProto, helper, numpy_helper

  from coordex.utils.quantize import MIN_QUANTIZED

  graph = model.graph
  nodes = []
  for init in list(graph.initializer):
    if init.data_type != TensorProto.FLOAT or len(init.dims) != 2 or init.dims[0] * init.dims[1] <= MIN_QUANTIZED:
      continue
    packed = _exact_int8(numpy_helper.to_array(init))
    if packed is None:
      continue
    values, scale, axis = packed
    graph.initializer.remove(init)
    graph.initializer.extend([numpy_helper.from_array(values, init.name + "_int8"),
                              numpy_helper.from_array(scale, init.name + "_scale")])
    nodes.append(helper.make_node("DequantizeLinear", [init.name + "_int8", init.name + "_scale"], [init.name],
                                  axis=axis, name=init.name + "_dequantize"))
  for node in reversed(nodes):
    graph.node.insert(0, node)


def export_policy_onnx(env: Any, task: str, policy: torch.nn.Module, path: str | Path) -> Path:
  """export_onnx with the metadata of `env` for the groups the policy reads. A policy acting through
  frozen latent priors is exported with them, as one graph to joint targets (coordex.train.latent_export)."""
  from coordex.train.latent_export import LatentChain, has_latent_actions

  if not has_latent_actions(env):
    return export_onnx(policy, path, policy_metadata(env, task, list(policy.obs_groups)))
  chain = LatentChain(env, policy)
  metadata = policy_metadata(env, task, chain.input_groups)
  metadata["computed_groups"] = [{"group": g, "prior_of": t} for g, t in chain.mean_groups.items()]
  for entry in metadata["actions"]:
    if entry["kind"] == LatentPriorAction.__name__:
      entry["target_output"], entry["decoded_output"] = f"{entry['term']}_target", f"{entry['term']}_decoded"
  return export_onnx(chain, path, metadata)


def read_metadata(path: str | Path) -> dict[str, Any]:
  import onnx

  model = onnx.load(str(path), load_external_data=False)
  for prop in model.metadata_props:
    if prop.key == META_KEY:
      return json.loads(prop.value)
  raise ValueError(f"{path}: no '{META_KEY}' metadata (not exported by coordex-train)")


def run_onnx(path: str | Path, obs: np.ndarray, output: str = "actions") -> np.ndarray:
  """One output of the exported policy (its actions, or a latent term's `<term>_target` or
  `<term>_decoded`) for a batch of observation vectors (onnx's reference evaluator)."""
  import onnx
  from onnx.reference import ReferenceEvaluator

  model = onnx.load(str(path))
  return ReferenceEvaluator(model).run([output], {model.graph.input[0].name: obs.astype(np.float32)})[0]
