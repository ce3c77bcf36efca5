"""Task policies: an arm-and-hand behaviour-cloning policy per task and robot, the autonomy
mode's driver (issue 26, item 1).

- `policies.task.policy`: `TaskPolicy` (load, reset, act -> action + uncertainty, validate);
- `policies.task.features`: what it sees (robot state, the target's cloud or pose, fixtures);
- `policies.task.model`: the ensemble of networks, optionally with arm/hand feature enhancement;
- `policies.task.losses`: L1, L2, direction, hand closure, auxiliary pose (each switchable);
- `policies.task.training`, `policies.task.pipeline`: behaviour cloning behind
  `tandem train policy`, from storage (`recorded`) or scripted demonstrations (`sim_demos`);
- `policies.task.evaluation`: autonomous success in simulation and the uncertainty's statistics;
- `policies.task.checkpoint`, `policies.task.validation`: refusals that say what to do.

Heavy imports (torch, the simulator) happen in the submodules that need them.
"""
