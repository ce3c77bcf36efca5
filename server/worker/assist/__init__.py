"""The worker side of the assisted modes: grasp planners, the steppable grasp controller, the
operator-gesture detectors (release, motion takeover) and the glue the session loop calls."""
