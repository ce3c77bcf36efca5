"""Session workers: one process per live session, running the fixed-rate control loop.

The server side is `handle.WorkerHandle`; the process side starts at `main.worker_main`. They
talk through `ipc` frames carrying the dataclasses of `messages` and, for the session's events,
of `events` (one type per kind, read as is on both sides).

Inside the worker, `build.build_runtime` builds the loop once (policies, first scene), and
`runtime.SessionRuntime` is the loop: each tick it applies the operator's presence
(`link`), commands and intents, judges the input into the arbiter (`control`), and asks the
session's control mode (`modes`: teleop, assist-manual, assist-neural) for its signals and the
arm's and hand's targets; it steps the `scene`, records through the episode `lifecycle`
(`recording`) and measures itself (`metrics`). `teleop` maps operator samples to joint targets,
`assist` holds the assisted modes' policies and gestures.
"""
