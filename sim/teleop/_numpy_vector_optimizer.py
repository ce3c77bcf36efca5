"""dex-retargeting's `VectorOptimizer` with its objective evaluated in numpy instead of torch.

Same loss (mean Huber distance between scaled human vectors and robot vectors), same analytic
gradient (chain rule through link-origin Jacobians and the mimic-joint adaptor); only the
arithmetic moves from torch autograd to a handful of numpy operations, which is what takes a solve
from ~2 ms to well under Neural Teleop's 1.41 ms. See `sim.teleop.retarget`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
from dex_retargeting.optimizer import VectorOptimizer


class NumpyVectorOptimizer(VectorOptimizer):
    """`VectorOptimizer` whose `get_objective_function` needs no torch."""

    def get_objective_function(
        self, target_vector: np.ndarray, fixed_qpos: np.ndarray, last_qpos: np.ndarray
    ) -> Callable[[np.ndarray, np.ndarray], float]:
        model, data = self.robot.model, self.robot.data
        frame_ids = list(self.computed_link_indices)
        origin = np.asarray(self.origin_link_indices, dtype=int)
        task = np.asarray(self.task_link_indices, dtype=int)
        target = np.asarray(target_vector, dtype=np.float64) * self.scaling
        last = np.asarray(last_qpos, dtype=np.float64)
        beta = float(self.huber_loss.beta)
        n_vectors = target.shape[0]
        qpos = np.zeros(self.num_joints)
        qpos[self.idx_pin2fixed] = fixed_qpos

        def objective(x: np.ndarray, grad: np.ndarray) -> float:
            qpos[self.idx_pin2target] = x
            if self.adaptor is not None:
                qpos[:] = self.adaptor.forward_qpos(qpos)[:]
            if grad.size > 0:
                # Also runs forward kinematics; frame Jacobians are then read without recomputing.
                pin.computeJointJacobians(model, data, qpos)
            else:
                pin.forwardKinematics(model, data, qpos)
            positions = np.array(
                [pin.updateFramePlacement(model, data, fid).translation for fid in frame_ids]
            )
            difference = positions[task] - positions[origin] - target
            distance = np.linalg.norm(difference, axis=1)
            quadratic = distance < beta
            huber = np.where(quadratic, 0.5 * distance**2 / beta, distance - 0.5 * beta)
            step = np.asarray(x, dtype=np.float64) - last
            value = float(huber.mean() + self.norm_delta * step @ step)
            if grad.size > 0:
                d_distance = np.where(quadratic, distance / beta, 1.0) / n_vectors
                safe = np.where(distance > 1e-12, distance, 1.0)
                d_vector = (d_distance / safe)[:, None] * difference  # (n_vectors, 3)
                d_position = np.zeros_like(positions)
                np.add.at(d_position, task, d_vector)
                np.add.at(d_position, origin, -d_vector)
                jacobians = np.stack(
                    [
                        pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
                        for fid in frame_ids
                    ]
                )  # (n_links, 3, nq): linear velocity of each link origin
                d_qpos = np.einsum("lk,lkq->q", d_position, jacobians)
                if self.adaptor is not None:
                    d_target = self.adaptor.backward_jacobian(d_qpos[None, :])[0]
                else:
                    d_target = d_qpos[self.idx_pin2target]
                grad[:] = d_target + 2.0 * self.norm_delta * step
            return value

        return objective
