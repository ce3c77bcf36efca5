"""Learned components: the neural switcher, the grasp policy, task policies, and their training
and evaluation code. Imports ``sim`` and ``storage``; never ``server`` or ``clients``."""
