"""A joint-position controller for hands whose joints are coupled by a linkage.

The action holds absolute targets for the *actuated* joints, in the order the caller chose
(Tandem's action order); each coupled joint's target is computed as
``clip(multiplier * target[driver] + offset, limits)``. ManiSkill's own mimic controller orders
its action by the articulation's joint indices and cannot mix coupled and free joints in one
action, which is why this exists.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from gymnasium import spaces
from mani_skill.agents.controllers.pd_joint_pos import (
    PDJointPosController,
    PDJointPosControllerConfig,
)
from mani_skill.utils.structs.types import Array


class CoupledJointPosController(PDJointPosController):
    """Absolute joint-position targets for actuated joints; coupled joints follow them."""

    config: CoupledJointPosControllerConfig

    def _initialize_joints(self) -> None:
        super()._initialize_joints()
        names = list(self.config.joint_names)
        self._actuated_idx = torch.tensor(
            [names.index(n) for n in self.config.actuated], dtype=torch.long, device=self.device
        )
        self._coupled_idx = torch.tensor(
            [names.index(n) for n in self.config.coupled], dtype=torch.long, device=self.device
        )
        self._driver_idx = torch.tensor(
            [names.index(d) for d, _, _ in self.config.coupled.values()],
            dtype=torch.long,
            device=self.device,
        )
        self._multiplier = torch.tensor(
            [m for _, m, _ in self.config.coupled.values()], device=self.device
        )
        self._offset = torch.tensor(
            [o for _, _, o in self.config.coupled.values()], device=self.device
        )
        limits = self.articulation.get_qlimits()[0, self.active_joint_indices]
        self._coupled_low = limits[self._coupled_idx, 0]
        self._coupled_high = limits[self._coupled_idx, 1]

    def _get_joint_limits(self) -> np.ndarray:
        return super()._get_joint_limits()[self._actuated_idx.cpu().numpy()]

    def _initialize_action_space(self) -> None:
        limits = self._get_joint_limits()
        self.single_action_space = spaces.Box(limits[:, 0], limits[:, 1], dtype=np.float32)

    def set_action(self, action: Array) -> None:
        action = self._preprocess_action(action)
        self._step = 0
        self._start_qpos = self.qpos
        target = self._start_qpos.clone()
        target[:, self._actuated_idx] = action.to(target.dtype)
        coupled = target[:, self._driver_idx] * self._multiplier + self._offset
        target[:, self._coupled_idx] = torch.maximum(
            torch.minimum(coupled, self._coupled_high), self._coupled_low
        )
        self._target_qpos = target
        self.set_drive_targets(self._target_qpos)


@dataclass
class CoupledJointPosControllerConfig(PDJointPosControllerConfig):
    """`actuated`: joints in action order; `coupled`: name -> (driver, multiplier, offset).

    `joint_names` must list every actuated and coupled joint (any order).
    """

    actuated: list[str] = field(default_factory=list)
    coupled: dict[str, tuple[str, float, float]] = field(default_factory=dict)
    controller_cls = CoupledJointPosController
