"""The worker side of the copilot mode: the hand policy a session runs (loaded once), the hand
it drives each step (sensing, command, grasp and release), and the proximity rule that closes
the hand when the operator brings it to the object."""
