"""Collecting training data through the real server (`tandem collect ...`)."""

from server.collect.switcher import CollectConfig, CollectReport, collect_switcher_episodes

__all__ = ["CollectConfig", "CollectReport", "collect_switcher_episodes"]
