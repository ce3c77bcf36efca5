"""Simulated human operators: stand-ins for a person in tests, benchmarks, evaluations, demos.

A simulated operator is an ordinary client (``clients.session``) that sees only what the server
shows any operator — object and end-effector poses in the robot base frame — and moves like a
person: minimum-jerk reaches timed by Fitts' law, 8-12 Hz physiological tremor, a reaction
delay, imprecise aim and the occasional botched grasp that it notices and retries. Skill presets
(``novice``, ``expert``) set speed, precision and mistake rate. It drives the robot through the
clutch in the tracking frame, inverting the server's announced alignment, closed-loop on the
end-effector pose it sees, with a VR hand (21 synthetic keypoints) or a 6-DoF controller.

Entry points: :func:`run_operator` with an :class:`OperatorConfig`, or ``tandem operator --sim``.
"""

from clients.sim_operator.runner import OperatorConfig, run_operator
from clients.sim_operator.skill import SKILLS, SkillPreset, get_skill
from clients.sim_operator.summary import RunSummary

__all__ = ["SKILLS", "OperatorConfig", "RunSummary", "SkillPreset", "get_skill", "run_operator"]
