"""Where to put the hand to grasp an object, per robot, from privileged object state.

xarm7_ability (numbers measured in this simulator, see the sim report):
- Tall objects (over `TOP_GRASP_MAX_HEIGHT`): a side power grasp. The palm faces away from the
  robot, fingers point left and 0.4 rad down (so the forearm clears the table), thumb side
  down and already rotated into opposition, standing out of the palm like a post. The hand
  comes down behind the object, moves forward along the palm normal until the object sits
  against the palm just past the thumb post, and closing the fingers wraps the object and
  presses it against palm and thumb, at the object's own height, so it does not tip.
- Low objects: a palm-down grasp pitched 0.4 rad (fingers forward and down), thumb flexed under
  the palm; the fingers hook the object's far side, the thumb its near side.
- The top cage grip (`ability_cage_grasp`), for hand-policy trials from where operators put the
  hand: palm down on the object's top, pitched by the object's height, thumb opposed like a
  post, fingers straight until the hand policy closes them.
What did not work: closing thumb and fingers together from a flat hand slaps light objects
away (the fingers sweep them along the palm before the thumb arrives); a palm-down grasp of a
tall object tips it over the thumb, because the fingers reach only its top; a side grasp with
horizontal fingers cannot get low enough, its forearm lands on the table.

panda: a top-down parallel-jaw grasp across the object's narrower horizontal axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.objects.meshes import footprint_radius, object_mesh
from sim.objects.spec import ObjectSpec
from sim.scripted.motion import make_pose, yaw_rotation

# Palm frame (link `base`): +z along the fingers, +y palm normal, x across the palm (thumb at
# -x).
# The palm's collision mesh ends 2.5 cm in front of the palm frame's origin plane (y = 0).
_PALM_SURFACE = 0.025
# Index and little finger tips of the open hand in the palm frame (measured in the simulator).
_OPEN_FINGER_TIPS = (np.array([-0.03, 0.0, 0.173]), np.array([0.034, 0.0, 0.168]))
# Panda TCP: +z is the approach direction, the fingers move along +-y.
_TCP_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


@dataclass(frozen=True)
class Grasp:
    """A grasp: EE pose in the robot base frame plus the hand postures around it."""

    ee_pose: np.ndarray  # 4x4 T_base_ee at the grasp
    pregrasp: np.ndarray  # 4x4: reached from above, then the hand moves straight to `ee_pose`
    preshape: np.ndarray  # hand targets while approaching
    closed: np.ndarray  # hand targets holding the object
    open: np.ndarray  # hand targets to release
    approach_height: float  # m above the grasp to start the vertical approach


@dataclass(frozen=True)
class AbilityGraspParams:
    """Object placement in the palm frame and hand postures of the side power grasp."""

    palm_gap: float = 0.0  # between the palm's surface and the object's
    across_palm: float = -0.01  # object centre along x_palm (negative: towards the index/thumb)
    past_thumb: float = 0.09  # along the fingers, from the palm origin to the object's side
    finger_tilt: float = 0.4  # rad the fingers point below horizontal: lifts the forearm
    # off the table (with horizontal fingers the forearm is as low as the object)
    min_finger_height: float = -0.02  # m above the table for the lowest (open) finger tip;
    # slightly negative: the little finger may brush the table, it is compliant
    backoff: float = 0.1  # m behind the grasp (along the palm normal) to start the approach
    thumb_opposition: float = -1.8
    thumb_preshape: float | None = None  # thumb rotation while approaching (None: opposed)
    finger_preshape: float = 0.3
    finger_closed: float = 1.6
    thumb_flex_closed: float = 0.3


def _top_and_centre(spec: ObjectSpec, T_base_obj: np.ndarray) -> tuple[float, np.ndarray]:
    vertices = object_mesh(spec).vertices @ T_base_obj[:3, :3].T + T_base_obj[:3, 3]
    return float(vertices[:, 2].max()), vertices


@dataclass(frozen=True)
class AbilityTopGraspParams:
    """Top-down grasp for low objects: palm down, fingers forward, thumb flexed under the palm."""

    top_gap: float = 0.0  # between the object's top and the fingers' underside (palm y = 0)
    pitch: float = 0.4  # rad the fingers point below horizontal: lifts the forearm off the table
    past_thumb: float = 0.10  # along the fingers, palm origin to the object's near side
    thumb_opposition: float = -1.8
    thumb_flex: float = 1.0  # thumb tip about 4 cm below the fingers, opposite them
    finger_preshape: float = 0.2
    finger_closed: float = 1.6
    thumb_flex_closed: float = 1.3


# Objects at most this tall are grasped from the top; taller ones from the side.
TOP_GRASP_MAX_HEIGHT = 0.05

# Palm down, fingers along +x: columns x_palm = -y, y_palm = -z, z_palm = +x.
_PALM_DOWN_FINGERS_FORWARD = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def ability_top_grasp(
    spec: ObjectSpec,
    T_base_obj: np.ndarray,
    params: AbilityTopGraspParams = AbilityTopGraspParams(),
) -> Grasp:
    """Palm-down grasp of a low object: the fingers hook its far side, the flexed thumb its near
    side, both within the object's height, so nothing tips."""
    top, _ = _top_and_centre(spec, T_base_obj)
    centre = T_base_obj[:3, 3]
    yaw = float(np.arctan2(centre[1], centre[0]))
    c, s_ = np.cos(params.pitch), np.sin(params.pitch)
    pitch = np.array([[c, 0.0, s_], [0.0, 1.0, 0.0], [-s_, 0.0, c]])  # about the world y axis
    rotation = yaw_rotation(yaw) @ pitch @ _PALM_DOWN_FINGERS_FORWARD
    radius = footprint_radius(spec)
    offset = np.array([0.0, top - centre[2] + params.top_gap, params.past_thumb + radius])
    position = centre - rotation @ offset
    p = params
    preshape = np.array([p.thumb_opposition] + [p.finger_preshape] * 4 + [p.thumb_flex])
    closed = np.array([p.thumb_opposition] + [p.finger_closed] * 4 + [p.thumb_flex_closed])
    open_hand = np.array([p.thumb_opposition] + [0.0] * 4 + [p.thumb_flex])
    pose = make_pose(rotation, position)
    above = make_pose(rotation, position + [0.0, 0.0, 0.05])
    return Grasp(pose, above, preshape, closed, open_hand, approach_height=0.08)


def ability_grasp(
    spec: ObjectSpec,
    T_base_obj: np.ndarray,
    params: AbilityGraspParams = AbilityGraspParams(),
    top_params: AbilityTopGraspParams = AbilityTopGraspParams(),
) -> Grasp:
    """The Ability-hand grasp for this object: from the top if it is low, else from the side."""
    top, vertices = _top_and_centre(spec, T_base_obj)
    if top - vertices[:, 2].min() <= TOP_GRASP_MAX_HEIGHT:
        return ability_top_grasp(spec, T_base_obj, top_params)
    return ability_side_grasp(spec, T_base_obj, params)


@dataclass(frozen=True)
class AbilityCageGraspParams:
    """The top cage grip operators use on the Ability hand, from privileged object state.

    The palm comes down along its normal onto the object's top, pitched so the fingers point
    forward and down (steeply over a low object, hardly at all over a tall one), the thumb
    opposed like a post on the object's near side and the fingers straight; closing flexes
    them about 1 rad so their tips cage the far side. It is the grasp family grasp synthesis
    found to lift (`policies.grasp.synthesis`, top cage grasps) and the one Tandem's simulated
    operators aim for when they teleoperate (by eye: `clients.sim_operator.grasp.TopGrip`);
    here sizes come from the mesh. `jitter` spreads the pose as a person's reaches spread.
    """

    pitch_low: float = 0.8  # rad below horizontal over an object of `low_half_height` or lower
    pitch_tall: float = 0.15  # ... of `tall_half_height` or taller; linear in between
    low_half_height: float = 0.02
    tall_half_height: float = 0.04
    palm_gap: float = 0.004  # between the palm's face and the object's top
    across_palm: float = -0.01  # object centre along x_palm
    past_thumb: float = 0.075  # along the fingers, palm origin to the object's near side
    backoff: float = 0.08  # m back along the palm normal to start the approach
    approach_height: float = 0.06
    min_finger_height: float = -0.02  # as the side grasp's: the little finger is compliant
    thumb_opposition: float = -1.6
    finger_closed: float = 1.0
    thumb_flex_closed: float = 0.3
    heading_jitter: float = 0.15  # rad, uniform +-, with an rng
    pitch_jitter: float = 0.1  # rad
    position_jitter: float = 0.01  # m per palm axis

    def pitch(self, half_height: float) -> float:
        share = np.clip((half_height - self.low_half_height)
                        / (self.tall_half_height - self.low_half_height), 0.0, 1.0)
        return float(self.pitch_low + share * (self.pitch_tall - self.pitch_low))


def ability_cage_preshape(params: AbilityCageGraspParams = AbilityCageGraspParams()
                          ) -> np.ndarray:
    """The open hand of the cage grip: thumb opposed, fingers straight, thumb not flexed (a
    flexed thumb or curled fingers strike the object's top on the way down)."""
    return np.array([params.thumb_opposition, 0.0, 0.0, 0.0, 0.0, 0.0])


def ability_cage_grasp(
    spec: ObjectSpec,
    T_base_obj: np.ndarray,
    params: AbilityCageGraspParams = AbilityCageGraspParams(),
    rng: np.random.Generator | None = None,
) -> Grasp:
    """The top cage grip of this object (see `AbilityCageGraspParams`); with `rng`, a jittered
    one, as one of many reaches."""
    p = params
    top, vertices = _top_and_centre(spec, T_base_obj)
    centre = T_base_obj[:3, 3]
    half = 0.5 * (top - float(vertices[:, 2].min()))
    unit = (lambda: 0.0) if rng is None else (lambda: float(rng.uniform(-1.0, 1.0)))
    yaw = float(np.arctan2(centre[1], centre[0])) + p.heading_jitter * unit()
    pitch = p.pitch(half) + p.pitch_jitter * unit()
    c, s_ = np.cos(pitch), np.sin(pitch)
    tilt = np.array([[c, 0.0, s_], [0.0, 1.0, 0.0], [-s_, 0.0, c]])  # about the world y axis
    rotation = yaw_rotation(yaw) @ tilt @ _PALM_DOWN_FINGERS_FORWARD
    towards_palm = float(np.max((centre - vertices) @ rotation[:, 1]))  # the top, seen by the palm
    in_hand = np.array([p.across_palm, _PALM_SURFACE + p.palm_gap + towards_palm,
                        p.past_thumb + footprint_radius(spec)])
    in_hand += p.position_jitter * np.array([unit(), max(0.0, unit()), unit()])
    position = centre - rotation @ in_hand
    lowest_tip = min((position + rotation @ tip)[2] for tip in _OPEN_FINGER_TIPS)
    position[2] += max(0.0, p.min_finger_height - lowest_tip)
    pregrasp = position - rotation[:, 1] * p.backoff
    closed = np.array([p.thumb_opposition] + [p.finger_closed] * 4 + [p.thumb_flex_closed])
    return Grasp(make_pose(rotation, position), make_pose(rotation, pregrasp),
                 ability_cage_preshape(p), closed, ability_cage_preshape(p),
                 approach_height=p.approach_height)


def ability_side_grasp(
    spec: ObjectSpec, T_base_obj: np.ndarray, params: AbilityGraspParams = AbilityGraspParams()
) -> Grasp:
    """Side power grasp of the Ability hand, palm facing radially away from the robot base."""
    centre = T_base_obj[:3, 3]
    yaw = float(np.arctan2(centre[1], centre[0]))
    tilt = params.finger_tilt
    # Palm facing away from the robot (+x), fingers to the left (+y) and `tilt` below horizontal,
    # thumb side down: columns x_palm, y_palm (normal), z_palm (fingers).
    c, s_ = np.cos(tilt), np.sin(tilt)
    hand = np.array([[0.0, 1.0, 0.0], [s_, 0.0, c], [c, 0.0, -s_]])
    rotation = yaw_rotation(yaw) @ hand
    radius = footprint_radius(spec)
    offset_in_palm = np.array(
        [params.across_palm, _PALM_SURFACE + params.palm_gap + radius, radius + params.past_thumb]
    )
    position = centre - rotation @ offset_in_palm
    lowest_tip = min((position + rotation @ tip)[2] for tip in _OPEN_FINGER_TIPS)
    position[2] += max(0.0, params.min_finger_height - lowest_tip)
    pregrasp = position - rotation[:, 1] * params.backoff
    p = params
    thumb_pre = p.thumb_opposition if p.thumb_preshape is None else p.thumb_preshape
    preshape = np.array([thumb_pre] + [p.finger_preshape] * 4 + [0.0])
    closed = np.array([p.thumb_opposition] + [p.finger_closed] * 4 + [p.thumb_flex_closed])
    open_hand = np.array([p.thumb_opposition] + [0.0] * 4 + [0.0])
    return Grasp(
        make_pose(rotation, position), make_pose(rotation, pregrasp), preshape, closed, open_hand,
        approach_height=0.12,
    )


def parallel_grasp(spec: ObjectSpec, T_base_obj: np.ndarray) -> Grasp:
    """Top-down grasp of the panda gripper across the object's narrower horizontal extent."""
    top, vertices = _top_and_centre(spec, T_base_obj)
    xy = vertices[:, :2] - vertices[:, :2].mean(axis=0)
    # Principal axes of the footprint: close the jaws along the minor one.
    _, vectors = np.linalg.eigh(xy.T @ xy)
    minor = vectors[:, 0]
    # TCP y = R_z(yaw) @ (0, -1, 0) = (sin yaw, -cos yaw); the jaws are symmetric, so take the
    # solution nearest the rest yaw (0) to keep the wrist away from its limits.
    yaw = float(np.arctan2(minor[0], -minor[1]))
    yaw = (yaw + np.pi / 2) % np.pi - np.pi / 2
    centre = T_base_obj[:3, 3]
    height = max(top - 0.03, 0.02)
    position = np.array([centre[0], centre[1], height])
    rotation = yaw_rotation(yaw) @ _TCP_DOWN
    return Grasp(
        make_pose(rotation, position),
        make_pose(rotation, position + [0.0, 0.0, 0.05]),
        preshape=np.array([0.04]),
        closed=np.array([0.0]),
        open=np.array([0.04]),
        approach_height=0.1,
    )
