"""The ``autonomy`` mode's parts: its configuration, the failure detectors that hand the robot
to the operator, the intervention-budget threshold of the uncertainty detector, and loading
the task policy (`server.worker.modes.autonomy` puts them together)."""
