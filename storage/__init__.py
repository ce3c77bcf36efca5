"""Tandem's episode storage: the database index, object store, MCAP recordings and exports.

Sub-packages:

- :mod:`storage.db` — SQLAlchemy models, engine factory, repositories, schema upgrades.
- :mod:`storage.objectstore` — where recordings and checkpoints live (local directory or S3).
- :mod:`storage.recording` — crash-safe MCAP episode recordings.
- :mod:`storage.export` — LeRobot, ManiSkill and rerun exports.

Every error this package raises on purpose derives from :class:`storage.errors.StorageError`.
Nothing here reads environment variables: callers pass URLs and directories explicitly.
"""
