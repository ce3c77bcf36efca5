"""The copilot's hand policy: it closes the dexterous hand on a grasp trigger, adapts its grip to
the fingertip contact forces, holds, and opens on release (DexGrasp Copilot's hand policy).

- `policies.hand.interface`: what every hand policy offers (`HandPolicy`, `HandCommand`);
- `policies.hand.force_controller`: the parametric force controller, eq. 1 per finger;
- `policies.hand.learned`: the GRU hand policy trained by behaviour cloning;
- `policies.hand.evaluation`: the tactile test (grasp, hold, shake) over held-out objects.

Heavy imports (torch, the simulator) happen in the submodules that need them.
"""
