"""`GraspPolicy`: at hand-over, sample K grasps from the CVAE, reject the infeasible ones, and
take the one closest to where the operator's hand is, rated lift chances breaking near-ties
(Neural Teleop Sec. III-D, Table II).

Rejection runs cheapest first, so that 128 candidates cost milliseconds:

1. table: any hand keypoint of the grasp or its pre-grasp below the table top, or the thumb's
   approach post (opposed, not yet flexed) deep in it at the grasp (`reach.thumb_post_clear`);
2. object collision: the palm block would sit inside the object's cloud;
3. likely failure: the grasp scorer (`policies.grasp.scorer`, trained on the synthesis lift
   tests, successes and failures) rates its lift probability below `min_success_probability`,
   or fewer than `min_neighbours` of the other samples agree with it
   (`policies.grasp.consensus`: an isolated sample). If this rejects every survivor of 1-2, or
   every one it accepts fails test 4, the `scorer_fallback` best-rated of those it rejected are
   tried too (a grasp worth trying beats handing back with nothing). Without a scorer only the
   neighbour test runs;
4. reach: converged IK for the pre-grasp and then the grasp, and at both configurations the
   arm's own links at least `arm_table_clearance` above the table (`policies.grasp.arm_clearance`:
   IK alone happily folds the elbow onto the table for low palm-down grasps near the robot).

The choice among the candidates that pass is the one of least cost

    cost = distance to the operator's hand + rating_weight * (1 - scorer's rating),

so closeness to the operator's hand (the seed's rule: the operator's intent) still counts,
and the rating decides between candidates within some centimetres of each other: with the
default 1 m, a rating better by 0.1 is worth 10 cm. The accepted candidates' ratings lie
between 0.85 and 1, so a candidate more than 15 cm nearer the hand than another always wins.
(`rating_weight=0` is the seed's nearest-first rule.) Chosen on train objects, then checked on
fresh held-out seeds; the figures are in docs/benchmarks.md, "Grasp policy (Table II)".

IK is the expensive test, so the least-cost candidate is found lazily: the survivors of 1-2 are
sorted by distance, rated `score_chunk` at a time in that order, and the cheapest rated one is
IK-checked once its cost is no more than the distance of the nearest unrated one (no unrated
candidate can cost less than its distance); the first that passes is the answer.

Distance to the operator's hand compares the candidate's *pre-grasp* (where the hand goes first)
with the operator's current palm pose: metres of position plus `rotation_weight` metres per
radian of orientation.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from policies.clouds import fixed_size_cloud
from policies.errors import NoFeasibleGraspError, PolicyInputError
from policies.geometry import pose7_to_matrix, rotation_angle
from policies.grasp.arm_clearance import ArmTableClearance
from policies.grasp.consensus import neighbour_counts
from policies.grasp.cvae import GraspCVAE
from policies.grasp.hand_geometry import PALM_SURFACE_Y, palm_frame_coordinates
from policies.grasp.hand_pose import HandPose, decode_hand_poses
from policies.grasp.reach import ReachConfig, solve_pose, table_clear, thumb_post_clear
from policies.grasp.scorer import GraspScorer
from sim.robots.specs import get_robot_spec
from sim.teleop.ik import ArmIK

# The palm block in the palm frame (see policies.grasp.hand_geometry), shrunk by the depth noise
# a cloud point may have, for the hand-object collision test.
_PALM_BOX_LOW = np.array([-0.038, -0.028, 0.004])
_PALM_BOX_HIGH = np.array([0.038, PALM_SURFACE_Y - 0.006, 0.108])


def palm_block_share(cloud: np.ndarray, wrists: np.ndarray) -> np.ndarray:
    """(K,) share of the (N, 3) base-frame `cloud` inside the palm block of each (K, 4, 4) palm
    pose: the hand-object collision test."""
    local = palm_frame_coordinates(cloud, wrists)  # (K, 3, N): one (K, N) slab per palm axis
    inside = np.ones((local.shape[0], local.shape[2]), dtype=bool)
    for axis in range(3):
        inside &= (local[:, axis] > _PALM_BOX_LOW[axis]) & (local[:, axis] < _PALM_BOX_HIGH[axis])
    return np.count_nonzero(inside, axis=1) / max(local.shape[2], 1)


@dataclass(frozen=True)
class GraspPolicyConfig:
    """Run-time settings of the grasp policy."""

    n_points: int = 256
    standoff: float = 0.06  # m from pre-grasp to grasp along the palm normal (as in training)
    rotation_weight: float = 0.05  # metres per radian in the distance to the operator's hand
    # Least-cost candidates IK-checked before giving up. Most proposals pass the first check;
    # the budget only runs out where low grasps near the robot fold the arm onto the table.
    # 12 gave up on 5 of 1670 held-out shared trials (box_03), 24 found a grasp in all 5.
    max_ik_checks: int = 24
    max_palm_points: float = 0.02  # share of cloud points allowed inside the palm block
    # The scorer's lift probability a candidate needs. On the scorer's validation objects (train
    # objects it was not fit on) 0.85 accepts 26 % of the lift tests, and 93 % of those lifted
    # (0.5: 84 %, 0.7: 89 %, 0.9: 91 %; the checkpoint's scorer_report has the table).
    min_success_probability: float = 0.85
    # Metres of distance to the operator's hand that a full unit of the scorer's rating is
    # worth in the choice between accepted candidates (0: the nearest accepted one). Shared
    # trials lifted from the sessions' press over the object (the "over" operator), train
    # objects, seeds 0-4: 0.2 -> 482/525, 0.5 -> 481, 1 -> 497, 2 -> 501, 5 -> 503; then 1
    # against 0.2 on fresh held-out seeds: over the object 541 against 518 of 560, beside it
    # 542 against 539 of 556 (an earlier check, held-out seeds 0-3 beside the object: 0 ->
    # 132/139, 0.2 -> 135/139, 0.5 -> 135/139).
    rating_weight: float = 1.0
    # Other samples of the K a candidate needs within `neighbour_radius` and `neighbour_angle`
    # of its wrist (`policies.grasp.consensus`); isolated samples are held back like those the
    # scorer rejects (0: off). On the same Table II trials at 4 against off: shared from
    # operator pre-grasps beside the object 2654 against 2630 of 2785 (95.3 / 94.4 %, seeds
    # 0-79); from the sessions' press over the object 1060 against 1058 of 1120; on train
    # objects from that press 951 against 950 of 1050. In sessions (two A/B runs of 60
    # `assist-manual` episodes, docs/benchmarks-history.md "Grasp policy (Table II)") the
    # hand-overs lifted 105 of 122 with it and 114 of 130 without: run-to-run spread, one way
    # and then the other.
    min_neighbours: int = 4
    neighbour_radius: float = 0.02
    neighbour_angle: float = float(np.radians(30.0))
    scorer_fallback: int = 8  # best-rated candidates kept when the scorer rejects them all
    score_chunk: int = 32  # candidates rated at a time, nearest first
    # m the arm links' collision meshes must stay above the table top at the converged IK of
    # the pre-grasp and the grasp (None: no arm test), see `policies.grasp.arm_clearance`. The
    # clear failures are deep: of 1004 executed shared-mode grasps (held-out seeds 0-3 and the
    # scorer's validation objects) those whose lowest arm point was below -2 cm lifted 5/17,
    # [-2, 0) cm 49/54, [0, 1) cm 38/41, >= 1 cm 799/892. The 1 cm margin allows for the
    # executor's IK settling a little differently; as a rule it did marginally better than 0
    # (135 vs 134 of 139 held-out shared trials).
    arm_table_clearance: float | None = 0.01
    reach: ReachConfig = field(default_factory=ReachConfig)


@dataclass(frozen=True)
class GraspProposal:
    """The chosen grasp and how it was chosen."""

    grasp: HandPose
    pregrasp: np.ndarray  # (4, 4)
    arm_q: np.ndarray  # IK solution of the grasp pose
    distance: float  # to the operator's hand (m-equivalent)
    n_sampled: int
    n_rejected_table: int
    n_rejected_collision: int
    n_ik_checked: int
    seconds: float
    n_rejected_scorer: int = 0  # rated unlikely to lift, or isolated among the samples
    n_rejected_arm: int = 0  # IK-checked candidates whose arm links would reach into the table
    success_probability: float | None = None  # the scorer's rating of the chosen grasp
    cost: float | None = None  # distance + rating_weight * (1 - success_probability)


def _as_matrix(pose: np.ndarray) -> np.ndarray:
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape == (4, 4):
        return pose
    if pose.shape == (7,):
        return pose7_to_matrix(pose)
    raise PolicyInputError(f"a hand pose is a 4x4 matrix or [xyz, wxyz], got shape {pose.shape}")


class GraspPolicy:
    """The CVAE grasp policy for one robot (Ability hand on the xArm7 by default)."""

    def __init__(
        self,
        model: GraspCVAE,
        version: str,
        robot: str = "xarm7_ability",
        config: GraspPolicyConfig = GraspPolicyConfig(),
        scorer: GraspScorer | None = None,
    ) -> None:
        self.model = model.eval()
        self.scorer = scorer.eval() if scorer is not None else None
        self.version = version
        self.spec = get_robot_spec(robot)
        self.config = config
        self.ik = ArmIK(self.spec)
        self.arm = ArmTableClearance(self.ik) if config.arm_table_clearance is not None else None
        self._lower = np.asarray(self.spec.hand_lower)
        self._upper = np.asarray(self.spec.hand_upper)
        names = self.spec.hand_joint_names
        self._thumb = [names.index(n) for n in ("thumb_q1", "thumb_q2") if n in names]

    @classmethod
    def load(
        cls, path: str | os.PathLike[str] | None = None, robot: str = "xarm7_ability",
        config: GraspPolicyConfig = GraspPolicyConfig(),
    ) -> GraspPolicy:
        """A policy around the checkpoint at `path` (default: the shipped one), with its scorer
        when the checkpoint has one."""
        from policies.grasp.checkpoint import load_grasp_models

        model, scorer, checkpoint = load_grasp_models(path)
        return cls(model, checkpoint.version, robot, config, scorer)

    def sample(
        self, points: np.ndarray, k: int, generator: torch.Generator | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """K grasps for an object cloud (M, 3) in the base frame: (K, 4, 4) wrists, (K, F)
        finger targets, and the fixed-size cloud they were sampled for."""
        if k < 1:
            raise PolicyInputError(f"k must be >= 1, got {k}")
        cloud = fixed_size_cloud(points, self.config.n_points, rng=np.random.default_rng(0))
        centroid = cloud.mean(axis=0)
        with torch.inference_mode():
            vectors = self.model.sample(torch.from_numpy(cloud - centroid), k, generator).numpy()
        wrists, fingers = decode_hand_poses(vectors, centroid, self._lower, self._upper)
        return wrists, fingers, cloud

    def _thumb_q(self, fingers: np.ndarray) -> np.ndarray:
        if len(self._thumb) != 2:
            return np.zeros((len(fingers), 2))
        return fingers[:, self._thumb]

    def _arm_meets_table(self, arm_q: np.ndarray) -> bool:
        # `self.arm` exists exactly when `arm_table_clearance` is set.
        clearance = self.config.arm_table_clearance
        if self.arm is None or clearance is None:
            return False
        return self.arm.lowest_point(arm_q) < self.config.reach.table_z + clearance

    def _palm_collides(self, wrists: np.ndarray, cloud: np.ndarray) -> np.ndarray:
        return palm_block_share(cloud, wrists) > self.config.max_palm_points

    def propose(
        self,
        points: np.ndarray,
        operator_hand_pose: np.ndarray,
        k: int = 128,
        arm_q: np.ndarray | None = None,
        generator: torch.Generator | None = None,
    ) -> GraspProposal:
        """The feasible grasp, among `k` samples, nearest to `operator_hand_pose` (4x4 or
        [xyz, wxyz] palm pose in the base frame). `arm_q` seeds the IK (default: rest pose).

        Raises `NoFeasibleGraspError` when every candidate is rejected."""
        started = time.perf_counter()
        wrists, fingers, cloud = self.sample(points, k, generator)
        return self.select(wrists, fingers, cloud, operator_hand_pose, arm_q, started)

    def select(
        self,
        wrists: np.ndarray,
        fingers: np.ndarray,
        cloud: np.ndarray,
        operator_hand_pose: np.ndarray,
        arm_q: np.ndarray | None = None,
        started: float | None = None,
    ) -> GraspProposal:
        """Among candidate grasps (K, 4, 4) / (K, F) for the object cloud (N, 3), the feasible
        one of least cost (distance to the operator's hand plus `rating_weight` times the
        scorer's doubt; see the module docstring for the tests)."""
        started = time.perf_counter() if started is None else started
        operator = _as_matrix(operator_hand_pose)
        cfg = self.config
        k = len(wrists)
        normals = wrists[:, :3, 1]
        pregrasps = wrists.copy()
        pregrasps[:, :3, 3] -= cfg.standoff * normals
        thumb = self._thumb_q(fingers)
        clear = table_clear(wrists, thumb, cfg.reach) & table_clear(pregrasps, thumb, cfg.reach)
        if len(self._thumb) == 2:
            clear &= thumb_post_clear(wrists, thumb[:, 0], cfg.reach)
        collides = self._palm_collides(wrists, cloud)
        isolated = np.zeros(k, dtype=bool)
        if cfg.min_neighbours > 0:
            isolated = (neighbour_counts(wrists, cfg.neighbour_radius, cfg.neighbour_angle)
                        < cfg.min_neighbours)
        keep = np.flatnonzero(clear & ~collides)
        distance = np.full(k, np.inf)
        distance[keep] = np.linalg.norm(pregrasps[keep, :3, 3] - operator[:3, 3], axis=1)
        distance[keep] += cfg.rotation_weight * rotation_angle(
            pregrasps[keep, :3, :3], operator[:3, :3])
        by_distance = keep[np.argsort(distance[keep], kind="stable")]
        seed = np.asarray(arm_q if arm_q is not None else self.spec.rest_arm_q, dtype=np.float64)
        probability = np.full(k, np.nan) if self.scorer is not None else np.ones(k)
        checked = n_rejected_scorer = n_rejected_arm = 0

        def cost(index: int) -> float:
            return float(distance[index] + cfg.rating_weight * (1.0 - probability[index]))

        def reachable(index: int) -> GraspProposal | None:
            nonlocal n_rejected_arm
            pre = solve_pose(self.ik, pregrasps[index], seed, cfg.reach)
            final = solve_pose(self.ik, wrists[index], pre.q, cfg.reach) if pre.converged else None
            if final is None or not final.converged:
                return None
            if self._arm_meets_table(pre.q) or self._arm_meets_table(final.q):
                n_rejected_arm += 1
                return None
            return GraspProposal(
                grasp=HandPose(wrists[index], fingers[index]),
                pregrasp=pregrasps[index],
                arm_q=final.q,
                distance=float(distance[index]),
                n_sampled=k,
                n_rejected_table=int(np.count_nonzero(~clear)),
                n_rejected_collision=int(np.count_nonzero(clear & collides)),
                n_ik_checked=checked,
                seconds=time.perf_counter() - started,
                n_rejected_scorer=n_rejected_scorer,
                n_rejected_arm=n_rejected_arm,
                success_probability=float(probability[index]) if self.scorer is not None else None,
                cost=cost(index),
            )

        # Least cost first, found lazily: candidates are rated `score_chunk` at a time, nearest
        # first, and since a candidate's cost is never below its distance, the cheapest rated
        # one is the cheapest of all once its cost is within the next unrated one's distance.
        # So the scorer's work grows with how far the answer lies, not with K.
        pending: list[int] = []  # rated, accepted, not yet IK-checked
        rated = 0
        while checked < cfg.max_ik_checks:
            bound = distance[by_distance[rated]] if rated < len(by_distance) else np.inf
            if pending:
                best = min(pending, key=lambda i: (cost(i), distance[i]))
                if cost(best) <= bound:
                    pending.remove(best)
                    checked += 1
                    if (proposal := reachable(best)) is not None:
                        return proposal
                    continue
            if rated >= len(by_distance):
                break
            chunk = by_distance[rated : rated + cfg.score_chunk]
            rated += len(chunk)
            if self.scorer is not None:
                probability[chunk] = self.scorer.probability(cloud, wrists[chunk], fingers[chunk])
            likely = chunk[(probability[chunk] >= cfg.min_success_probability) & ~isolated[chunk]]
            n_rejected_scorer += len(chunk) - len(likely)
            pending.extend(int(i) for i in likely)
        if checked < cfg.max_ik_checks:
            # Every candidate rated likely failed the reach test, or none was rated likely:
            # the best-rated of the rest are tried before handing back with nothing.
            unlikely = by_distance[(probability[by_distance] < cfg.min_success_probability)
                                   | isolated[by_distance]]
            by_rating = np.argsort(-probability[unlikely], kind="stable")
            fallback = unlikely[by_rating[: cfg.scorer_fallback]]
            n_rejected_scorer -= len(fallback)
            for index in sorted(fallback, key=lambda i: (cost(i), distance[i])):
                if checked >= cfg.max_ik_checks:
                    break
                checked += 1
                if (proposal := reachable(index)) is not None:
                    return proposal
        raise NoFeasibleGraspError(
            f"no feasible grasp among {k} candidates: {np.count_nonzero(~clear)} hit the table, "
            f"{np.count_nonzero(clear & collides)} collide with the object, {n_rejected_scorer} "
            f"rated unlikely to lift or isolated, {checked} failed IK ({n_rejected_arm} of them: "
            f"the arm would meet the table)"
        )
