"""Session workers: one process per live session, running the fixed-rate control loop.

The server side is `handle.WorkerHandle`; the process side starts at `main.worker_main`. They
talk through `ipc` frames carrying the dataclasses of `messages`.
"""
