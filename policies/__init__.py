"""Learned components: the neural switcher, the grasp policy, task policies, and their training
and evaluation code. Imports ``sim`` and ``storage``; never ``server`` or ``clients``.

- `policies.switcher`: when to hand control to the grasp policy (`SwitchDetector`);
- `policies.grasp`: which grasp to make (`GraspPolicy`) and how (`GraspExecutor`);
- `policies.checkpoints`: versioned checkpoint files (`CheckpointError` on bad ones);
- `policies.bench`: inference latency against Neural Teleop's Table V.
"""
