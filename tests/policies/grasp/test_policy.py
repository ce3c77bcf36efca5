import numpy as np
import pytest

from policies.errors import NoFeasibleGraspError
from policies.grasp.cvae import GraspCVAE
from policies.grasp.hand_pose import pose_dim
from policies.grasp.policy import (
    _PALM_BOX_HIGH,
    _PALM_BOX_LOW,
    GraspPolicy,
    GraspPolicyConfig,
    palm_block_share,
)

# The hand-built candidate sets below are not samples of a distribution: the neighbour test
# (`policies.grasp.consensus`) is off unless a test is about it.
HAND_BUILT = GraspPolicyConfig(min_neighbours=0)
PALM_DOWN = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
ONE_UNLIKELY_ONE_UNREACHABLE = "1 rated unlikely to lift or isolated, 1 failed IK"


def _palm_down(x: float, y: float, z: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = PALM_DOWN
    pose[:3, 3] = [x, y, z]
    return pose


def _policy() -> GraspPolicy:
    return GraspPolicy(GraspCVAE(pose_dim(6), point_widths=(8,), hidden=(8,)), "test",
                       config=HAND_BUILT)


def test_picks_the_nearest_candidate_that_passes_every_test() -> None:
    candidates = {
        "below_table": _palm_down(0.85, 0.0, -0.05),
        "in_object": _palm_down(0.80, 0.0, 0.20),
        "out_of_reach": _palm_down(1.20, 0.0, 0.30),
        "near_feasible": _palm_down(0.45, 0.0, 0.25),
        "far_feasible": _palm_down(0.35, 0.10, 0.25),
    }
    wrists = np.stack(list(candidates.values()))
    fingers = np.tile([-1.2, 1.2, 1.2, 1.2, 1.2, 0.8], (len(wrists), 1))
    # The object sits inside the palm block of "in_object", far from the feasible ones.
    cloud = np.random.default_rng(0).normal([0.85, 0.0, 0.21], 0.005, (64, 3))
    operator = _palm_down(0.9, 0.0, 0.3)  # nearest are the three infeasible ones
    proposal = _policy().select(wrists, fingers, cloud, operator)
    assert np.allclose(proposal.grasp.wrist, candidates["near_feasible"])
    assert proposal.n_rejected_table == 1 and proposal.n_rejected_collision == 1
    assert proposal.n_ik_checked == 2  # "out_of_reach" was tried first and failed IK
    assert np.allclose(proposal.pregrasp[:3, 3], [0.45, 0.0, 0.31])


def test_the_operator_pose_decides_between_feasible_candidates() -> None:
    wrists = np.stack([_palm_down(0.45, 0.0, 0.25), _palm_down(0.35, 0.10, 0.25)])
    fingers = np.zeros((2, 6))
    cloud = np.full((8, 3), [0.9, -0.3, 0.02])
    near_second = _palm_down(0.35, 0.12, 0.33)
    assert np.allclose(_policy().select(wrists, fingers, cloud, near_second).grasp.wrist, wrists[1])


def test_no_feasible_candidate_raises() -> None:
    wrists = np.stack([_palm_down(0.85, 0.0, -0.05)])
    with pytest.raises(NoFeasibleGraspError, match="hit the table"):
        _policy().select(wrists, np.zeros((1, 6)), np.zeros((4, 3)), _palm_down(0.4, 0, 0.3))


def _scorer_rejecting_far_wrists():
    """A real `GraspScorer` whose weights make its rating depend on one input only: the
    candidate's wrist x relative to the cloud centroid (logit 5 - 20 * max(x, 0))."""
    import torch

    from policies.grasp.scorer import GraspScorer

    scorer = GraspScorer(pose_dim(6), n_points=8, point_widths=(4,), hidden=(4,))
    with torch.no_grad():
        for parameter in scorer.parameters():
            parameter.zero_()
        first, last = scorer.head[0], scorer.head[-1]
        first.weight[0, scorer.points.out_dim + 0] = 1.0  # wrist x, pose_mean 0 / pose_std 1
        last.weight[0, 0] = -20.0
        last.bias[0] = 5.0
    return scorer


def test_the_scorer_rejects_a_likely_failure_even_when_it_is_nearest() -> None:
    cloud = np.random.default_rng(1).normal([0.40, 0.0, 0.02], 0.005, (32, 3))
    far_past = _palm_down(0.40 + 0.5, 0.0, 0.25)  # 0.5 m past the centroid: logit -5, rejected
    good = _palm_down(0.35, 0.0, 0.25)  # before the centroid: logit 5
    wrists = np.stack([far_past, good])
    fingers = np.zeros((2, 6))
    policy = GraspPolicy(GraspCVAE(pose_dim(6), point_widths=(8,), hidden=(8,)), "test",
                         config=HAND_BUILT, scorer=_scorer_rejecting_far_wrists())
    proposal = policy.select(wrists, fingers, cloud, far_past)
    assert np.allclose(proposal.grasp.wrist, good)
    assert proposal.n_rejected_scorer == 1 and proposal.success_probability > 0.99


def test_when_the_scorer_rejects_everything_the_best_rated_stay_candidates() -> None:
    cloud = np.random.default_rng(2).normal([0.40, 0.0, 0.02], 0.005, (32, 3))
    worse, better = _palm_down(0.40 + 0.6, 0.0, 0.25), _palm_down(0.40 + 0.4, 0.0, 0.25)
    policy = GraspPolicy(GraspCVAE(pose_dim(6), point_widths=(8,), hidden=(8,)), "test",
                         config=GraspPolicyConfig(scorer_fallback=1, min_neighbours=0),
                         scorer=_scorer_rejecting_far_wrists())
    with pytest.raises(NoFeasibleGraspError, match=ONE_UNLIKELY_ONE_UNREACHABLE):
        # Only the better-rated one stays, and it is out of the arm's reach.
        policy.select(np.stack([worse, better]), np.zeros((2, 6)), cloud, worse)


def test_when_every_likely_candidate_is_out_of_reach_the_best_rated_of_the_rest_are_tried() -> None:
    cloud = np.random.default_rng(4).normal([0.40, 0.0, 0.02], 0.005, (32, 3))
    likely_unreachable = _palm_down(0.35, 0.9, 0.25)  # rated ~0.99, 0.9 m to the robot's side
    unlikely_reachable = _palm_down(0.40 + 0.2, 0.0, 0.25)  # 0.2 m past the centroid: p ~0.73
    wrists, fingers = np.stack([likely_unreachable, unlikely_reachable]), np.zeros((2, 6))
    proposal = _rated_policy().select(wrists, fingers, cloud, likely_unreachable)
    assert np.allclose(proposal.grasp.wrist, unlikely_reachable)
    assert proposal.n_ik_checked == 2 and proposal.success_probability < 0.85
    with pytest.raises(NoFeasibleGraspError, match=ONE_UNLIKELY_ONE_UNREACHABLE):
        # No fallback left: the one the scorer rejected is not tried.
        _rated_policy(scorer_fallback=0).select(wrists, fingers, cloud, likely_unreachable)


def test_a_grasp_that_folds_the_arm_onto_the_table_is_rejected() -> None:
    # Palm down low and close to the robot (held-out box_03's failing grasps): IK reaches it only
    # with link5 ~5 cm into the table; the hand itself clears the table.
    folded, safe = _palm_down(0.3127, -0.1257, 0.0733), _palm_down(0.40, -0.12, 0.16)
    wrists, fingers = np.stack([folded, safe]), np.zeros((2, 6))
    cloud = np.full((8, 3), [0.9, -0.3, 0.02])
    operator = _palm_down(0.31, -0.12, 0.14)  # nearest to the folded one
    proposal = _policy().select(wrists, fingers, cloud, operator)
    assert np.allclose(proposal.grasp.wrist, safe)
    assert proposal.n_rejected_arm == 1 and proposal.n_ik_checked == 2
    without = GraspPolicy(GraspCVAE(pose_dim(6), point_widths=(8,), hidden=(8,)), "test",
                          config=GraspPolicyConfig(arm_table_clearance=None, min_neighbours=0))
    assert np.allclose(without.select(wrists, fingers, cloud, operator).grasp.wrist, folded)


def _rated_policy(**config):
    config.setdefault("min_neighbours", 0)
    return GraspPolicy(GraspCVAE(pose_dim(6), point_widths=(8,), hidden=(8,)), "test",
                       config=GraspPolicyConfig(**config), scorer=_scorer_rejecting_far_wrists())


def test_rating_weight_trades_distance_against_the_scorers_rating() -> None:
    cloud = np.random.default_rng(3).normal([0.40, 0.0, 0.02], 0.005, (32, 3))
    # Rated by wrist x past the centroid: 0.10 m past -> logit 3 (p 0.95), at it -> p 0.99.
    nearer_worse, farther_better = _palm_down(0.50, 0.0, 0.25), _palm_down(0.40, 0.0, 0.25)
    wrists, fingers = np.stack([nearer_worse, farther_better]), np.zeros((2, 6))
    operator = _palm_down(0.47, 0.0, 0.31)  # 3 cm from the first pre-grasp, 7 cm from the second
    nearest = _rated_policy(rating_weight=0.0).select(wrists, fingers, cloud, operator)
    assert np.allclose(nearest.grasp.wrist, nearer_worse)
    # 0.04 m of distance against 0.04 of rating: a weight of 2 m per unit prefers the better one,
    # 0.5 m does not.
    by_distance = _rated_policy(rating_weight=0.5).select(wrists, fingers, cloud, operator)
    assert np.allclose(by_distance.grasp.wrist, nearer_worse)
    chosen = _rated_policy(rating_weight=2.0).select(wrists, fingers, cloud, operator)
    assert np.allclose(chosen.grasp.wrist, farther_better)
    assert chosen.cost == pytest.approx(chosen.distance + 2.0 * (1 - chosen.success_probability))


def test_the_lazy_search_finds_the_least_cost_candidate_of_all() -> None:
    """Rated a few at a time, nearest first, the answer is still the global least-cost one."""
    from policies.grasp.reach import solve_pose

    rng = np.random.default_rng(4)
    cloud = rng.normal([0.40, -0.35, 0.02], 0.005, (32, 3))
    positions = rng.uniform([0.32, -0.15, 0.2], [0.55, 0.15, 0.3], (24, 3))
    wrists = np.stack([_palm_down(x, y, z) for x, y, z in positions])
    fingers = np.zeros((len(wrists), 6))
    # Nearest the operator stand the candidates the scorer rates lowest (furthest past the
    # centroid), so with a weight the answer lies beyond the first few rated.
    operator = _palm_down(0.56, 0.05, 0.3)
    answers = set()
    for weight in (0.0, 1.0, 3.0):
        policy = _rated_policy(rating_weight=weight, score_chunk=3, max_ik_checks=len(wrists))
        chosen = policy.select(wrists, fingers, cloud, operator)
        # Brute force: every candidate rated, tested and costed.
        probability = policy.scorer.probability(cloud, wrists, fingers)
        pre = wrists.copy()
        pre[:, :3, 3] -= policy.config.standoff * wrists[:, :3, 1]
        costs = []
        for i in range(len(wrists)):
            a = solve_pose(policy.ik, pre[i], np.asarray(policy.spec.rest_arm_q))
            b = solve_pose(policy.ik, wrists[i], a.q)
            feasible = a.converged and b.converged and probability[i] >= 0.85
            distance = np.linalg.norm(pre[i, :3, 3] - operator[:3, 3])
            costs.append(distance + weight * (1 - probability[i]) if feasible else np.inf)
        assert np.isfinite(min(costs)) and sum(np.isfinite(costs)) > 5
        assert np.allclose(chosen.grasp.wrist, wrists[int(np.argmin(costs))]), weight
        answers.add(int(np.argmin(costs)))
    assert len(answers) == 3  # the weights matter here


def _cluster(
    centre: np.ndarray, n: int, spread: float, rng: np.random.Generator
) -> list[np.ndarray]:
    return [_palm_down(*(centre + rng.uniform(-spread, spread, 3))) for _ in range(n)]


def test_an_isolated_sample_is_held_back_for_one_that_others_agree_with() -> None:
    rng = np.random.default_rng(5)
    cloud = np.full((8, 3), [0.9, -0.3, 0.02])
    isolated = _palm_down(0.45, 0.0, 0.25)  # nearest the operator, no other sample near it
    agreed = _cluster(np.array([0.38, 0.08, 0.25]), 6, 0.005, rng)  # six within 1.7 cm
    wrists = np.stack([isolated, *agreed])
    fingers = np.zeros((len(wrists), 6))
    operator = _palm_down(0.45, 0.0, 0.31)
    policy = GraspPolicy(GraspCVAE(pose_dim(6), point_widths=(8,), hidden=(8,)), "test",
                         config=GraspPolicyConfig(min_neighbours=4))
    chosen = policy.select(wrists, fingers, cloud, operator)
    assert any(np.allclose(chosen.grasp.wrist, w) for w in agreed)
    assert chosen.n_rejected_scorer == 1  # the isolated one
    # Off, the nearest wins.
    assert np.allclose(_policy().select(wrists, fingers, cloud, operator).grasp.wrist, isolated)


def test_when_every_sample_is_isolated_the_best_of_them_is_still_tried() -> None:
    cloud = np.full((8, 3), [0.9, -0.3, 0.02])
    wrists = np.stack([_palm_down(0.45, 0.0, 0.25), _palm_down(0.35, 0.10, 0.25)])
    policy = GraspPolicy(GraspCVAE(pose_dim(6), point_widths=(8,), hidden=(8,)), "test",
                         config=GraspPolicyConfig(min_neighbours=4))
    chosen = policy.select(wrists, np.zeros((2, 6)), cloud, _palm_down(0.45, 0.0, 0.31))
    assert np.allclose(chosen.grasp.wrist, wrists[0])


def test_palm_block_share_counts_the_points_inside_each_palm_block() -> None:
    rng = np.random.default_rng(3)
    wrists = np.tile(np.eye(4), (6, 1, 1))
    for wrist in wrists:
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        wrist[:3, :3] = q * np.sign(np.linalg.det(q))
        wrist[:3, 3] = rng.normal(0.0, 0.03, 3)
    # Points around the blocks, so that some fall inside each and some outside.
    cloud = rng.normal(0.0, 0.06, (400, 3))
    share = palm_block_share(cloud, wrists)
    for k, wrist in enumerate(wrists):
        local = (cloud - wrist[:3, 3]) @ wrist[:3, :3]  # R^T (p - t), row-wise
        inside = np.all((local > _PALM_BOX_LOW) & (local < _PALM_BOX_HIGH), axis=1)
        assert share[k] == pytest.approx(inside.mean())
    assert 0.0 < share.min() and share.max() < 1.0
