"""The grasp policy: a CVAE over hand poses conditioned on the object's cloud (Neural Teleop
Sec. III-D), trained on grasps that lifted objects in simulation, and the pieces around it —
synthesis and lift tests, a grasp scorer trained on every lift test (a feasibility filter),
feasibility (table, object, IK reach), the executor that carries a grasp out in a `Workcell`, a
top-down heuristic baseline, and Table II evaluation.

Heavy imports (torch, the simulator) happen in the submodules that need them.
"""
