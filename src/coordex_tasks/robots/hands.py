"""What the hand stages need to know of a dexterous right hand, one `HandSpec` per hand.

The hand tracking teacher, the hand motion library, the hand prior and the tasks on the priors read
their joints, keypoints, fingertips, palm and grasp poses from a spec, so swapping the hand (paper
App. Real-World Demos: a G1 with a Unitree Dex3-1) swaps the spec and nothing else. The residual
interface stays the same: 12 latent hand actions whatever the hand's joint count.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from coordex.scene import ContactSensorCfg, EntityCfg
from coordex.scene.names import resolve_values
from coordex_tasks.robots import dex3, g1_with_hand, wuji_hand


@dataclass(frozen=True)
class HandSpec:
  name: str
  """Short name: the shipped artifacts are policies/hand_grasp_tracking_<name> and priors/hand_<name>_grasp."""
  joint_names: tuple[str, ...]
  """The hand's hinges in model order."""
  open_joint_pos: dict[str, float]
  """{pattern: rad} of the open hand (the default pose)."""
  palm_body: str
  """The link the fingers hang off; the floating hand's free root and the prior's wrist frame."""
  palm_site: str
  """A site on the palm surface the fingers close toward (the reach and palm-facing terms)."""
  palm_normal: tuple[float, float, float]
  """Unit vector out of the palm surface, in the palm body's frame."""
  finger_names: tuple[str, ...]
  """Thumb first."""
  fingertip_bodies: tuple[str, ...]
  fingertip_sites: tuple[str, ...]
  proximal_bodies: tuple[str, ...]
  """Keypoint group 'level1' of the tracking terms: each finger's first link past the palm."""
  distal_bodies: tuple[str, ...]
  """Keypoint group 'level2': the links after those."""
  thumb_joints: tuple[str, ...]
  power_grasp: dict[str, float]
  """{pattern: rad} of a power grasp on the 6.5 cm bottle."""
  library_poses: dict[str, dict[str, float]] = field(default_factory=dict)
  """Named finger poses ({pattern: rad} over the open hand) the synthetic library clips move through."""
  robot: Callable[..., EntityCfg] | None = None
  """The G1 carrying this hand on its right wrist."""
  floating: Callable[..., EntityCfg] | None = None
  """The hand alone on a free root driven kinematically (the hand teacher's robot)."""

  @property
  def keypoint_bodies(self) -> tuple[str, ...]:
    return (self.palm_body, *self.proximal_bodies, *self.distal_bodies)

  @property
  def keypoints(self) -> tuple[str, ...]:
    """Bodies, then fingertip sites: the tracking terms' keypoints."""
    return (*self.keypoint_bodies, *self.fingertip_sites)

  @property
  def other_finger_joints(self) -> tuple[str, ...]:
    return tuple(j for j in self.joint_names if j not in self.thumb_joints)

  @property
  def tip_sensors(self) -> tuple[str, ...]:
    """Names of the fingertip contact sensors `contact_sensors` declares, thumb first."""
    return tuple(f"{finger}_tip_contact" for finger in self.finger_names)

  def contact_sensors(self, object_body: str, entity: str = "robot") -> tuple[ContactSensorCfg, ...]:
    """One sensor per fingertip link against `object_body` ('<entity>/<body>'), named as `tip_sensors`."""
    return tuple(ContactSensorCfg(name=name, body=f"{entity}/{body}", other_body=object_body)
                 for name, body in zip(self.tip_sensors, self.fingertip_bodies))

  def pose(self, values: dict[str, float]) -> np.ndarray:
    """Joint vector (model order) of the open hand with `values` ({pattern: rad}) over it."""
    out = np.zeros(len(self.joint_names))
    for index, value in resolve_values({**self.open_joint_pos, **values}, list(self.joint_names), "joint").items():
      out[index] = value
    return out

  def closure(self, joint_pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(thumb, fingers) closure of each row of `joint_pos` (T, joints): its projection on the way from
    the open pose to the power grasp, 0 open and 1 closed, for the thumb's joints and the others'."""
    open_, closed = self.pose({}), self.pose(self.power_grasp)
    thumb = np.isin(self.joint_names, self.thumb_joints)
    out = []
    for cols in (thumb, ~thumb):
      way = closed[cols] - open_[cols]
      out.append((joint_pos[:, cols] - open_[cols]) @ way / (way @ way))
    return out[0], out[1]

  def at_closure(self, thumb: np.ndarray, fingers: np.ndarray) -> np.ndarray:
    """Joint rows (T, joints) at the given closures (T,) between the open pose (0) and the power grasp
    (1); a closure outside [0, 1] is an error (ValueError), as it would leave the joint ranges."""
    for name, c in (("thumb", thumb), ("fingers", fingers)):
      if np.any(c < -1e-6) or np.any(c > 1 + 1e-6):
        raise ValueError(f"{self.name}: {name} closure spans [{c.min():.3f}, {c.max():.3f}], give values in [0, 1]")
    open_, closed = self.pose({}), self.pose(self.power_grasp)
    is_thumb = np.isin(self.joint_names, self.thumb_joints)
    c = np.where(is_thumb, np.clip(thumb, 0, 1)[:, None], np.clip(fingers, 0, 1)[:, None])
    return open_ + c * (closed - open_)


def retarget_fingers(joint_pos: np.ndarray, source: HandSpec, target: HandSpec) -> np.ndarray:
  """The target hand's joints for the source hand's rows (T, source joints), matched by closure: the thumb's
  closure and the other fingers' (each clamped to [0, 1], the range between the two hands' open and power
  poses) carry over. Enough for the hand library's references, which are kinematic: no object is held."""
  if source is target:
    return joint_pos.copy()
  thumb, fingers = source.closure(joint_pos)
  return target.at_closure(np.clip(thumb, 0.0, 1.0), np.clip(fingers, 0.0, 1.0))


WUJI = HandSpec(
  name="wuji",
  joint_names=wuji_hand.WUJI_JOINT_NAMES,
  open_joint_pos=wuji_hand.WUJI_OPEN_JOINT_POS,
  palm_body=wuji_hand.WUJI_PALM_BODY,
  palm_site=wuji_hand.WUJI_PALM_SITE,
  palm_normal=(1.0, 0.0, 0.0),
  finger_names=wuji_hand.WUJI_FINGER_NAMES,
  fingertip_bodies=wuji_hand.WUJI_FINGERTIP_BODIES,
  fingertip_sites=wuji_hand.WUJI_FINGERTIP_SITES,
  proximal_bodies=tuple(f"right_finger{f}_link2" for f in range(1, 6)),
  distal_bodies=tuple(f"right_finger{f}_link{k}" for f in range(1, 6) for k in (3, 4)),
  thumb_joints=tuple(f"right_finger1_joint{k}" for k in range(1, 5)),
  power_grasp=wuji_hand.WUJI_POWER_GRASP,
  library_poses={
    "open": {},
    "power": wuji_hand.WUJI_POWER_GRASP,
    "preshape": {k: 0.5 * v for k, v in wuji_hand.WUJI_POWER_GRASP.items()},
    "pinch": {"right_finger1_joint1": 0.9, "right_finger1_joint2": 0.6, "right_finger1_joint3": 0.5,
              "right_finger1_joint4": 0.5, "right_finger2_joint1": 0.8, "right_finger2_joint3": 0.7,
              "right_finger2_joint4": 0.5, "right_finger[3-5]_joint1": 0.2},
    "hook": {"right_finger[2-5]_joint1": 0.3, "right_finger[2-5]_joint3": 1.2, "right_finger[2-5]_joint4": 1.0},
  },
  robot=g1_with_hand.g1_wuji_entity,
  floating=wuji_hand.floating_wuji_hand_entity,
)
"""The 20-DoF WUJI hand: the paper's simulation hand."""

DEX3 = HandSpec(
  name="dex3",
  joint_names=dex3.DEX3_JOINT_NAMES,
  open_joint_pos=dex3.DEX3_OPEN_JOINT_POS,
  palm_body=dex3.DEX3_PALM_BODY,
  palm_site=dex3.DEX3_PALM_SITE,
  palm_normal=(0.0, 1.0, 0.0),
  finger_names=("thumb", "index", "middle"),
  fingertip_bodies=dex3.DEX3_FINGERTIP_BODIES,
  fingertip_sites=dex3.DEX3_FINGERTIP_SITES,
  proximal_bodies=("right_hand_thumb_1_link", "right_hand_index_0_link", "right_hand_middle_0_link"),
  distal_bodies=("right_hand_thumb_2_link", "right_hand_index_1_link", "right_hand_middle_1_link"),
  thumb_joints=dex3.DEX3_JOINT_NAMES[:3],
  power_grasp=dex3.DEX3_POWER_GRASP,
  library_poses={
    "open": {},
    "power": dex3.DEX3_POWER_GRASP,
    "preshape": {k: 0.5 * v for k, v in dex3.DEX3_POWER_GRASP.items()},
    "pinch": {"right_hand_thumb_1_joint": -0.3, "right_hand_thumb_2_joint": -0.6, "right_hand_index_0_joint": 0.8,
              "right_hand_index_1_joint": 0.6},
    "hook": {"right_hand_(index|middle)_0_joint": 0.4, "right_hand_(index|middle)_1_joint": 1.4},
  },
  robot=g1_with_hand.g1_dex3_entity,
  floating=dex3.floating_dex3_entity,
)
"""The 7-DoF Unitree Dex3-1 hand (thumb, index, middle): the hardware-replay variant."""

HANDS = {hand.name: hand for hand in (WUJI, DEX3)}


def fingertip_contact_sensors(object_body: str, entity: str = "robot", hand: HandSpec = WUJI) -> tuple[ContactSensorCfg, ...]:
  """The hand's fingertip contact sensors against `object_body` (HandSpec.contact_sensors); each reads
  found + net force (4 values), named '<finger>_tip_contact', thumb first."""
  return hand.contact_sensors(object_body, entity)
