"""The neural switcher: when to hand control from the operator to the grasp policy.

PointNet over the object cloud in the robot base frame ⊕ joint positions -> MLP -> sigmoid,
trained with Neural Teleop's soft labels and BCE; at run time `SwitchDetector` fires at the first
frame with p > 0.9.
"""

from policies.switcher.detector import SwitchDecision, SwitchDetector
from policies.switcher.features import VARIANTS, SwitcherVariant
from policies.switcher.labels import soft_label, soft_switch_labels
from policies.switcher.model import SwitcherNet

__all__ = [
    "VARIANTS",
    "SwitchDecision",
    "SwitchDetector",
    "SwitcherNet",
    "SwitcherVariant",
    "soft_label",
    "soft_switch_labels",
]
