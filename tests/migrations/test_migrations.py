"""The migrations and the models agree, and the migrations run both ways on real data."""

from __future__ import annotations

import shutil
import uuid
from pathlib import Path

import pytest
from alembic import command
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import text

from storage.db import (
    ControlSource,
    Database,
    EpisodeFilter,
    append_control_segment,
    append_event,
    create_api_key,
    create_dataset,
    create_episode,
    create_operator,
    create_session,
    create_training_run,
    current_revision,
    downgrade_database,
    finish_episode,
    head_revision,
    list_episodes,
    register_device,
    register_policy_version,
    set_session_creator,
    upgrade_database,
)
from storage.db.engine import create_database_engine
from storage.db.migrate import MIGRATIONS_DIR, alembic_config
from storage.db.models import Base
from tests.migrations.schema import tables

TABLES = {
    "operators",
    "devices",
    "sessions",
    "episodes",
    "control_segments",
    "events",
    "policy_versions",
    "datasets",
    "dataset_episodes",
    "training_runs",
    "calibrations",
    "api_keys",
    "session_creators",
    "episode_tags",
    "episode_reviews",
    "episode_spans",
    "episode_quality",
    "episode_quality_flags",
    "policy_releases",
    "policy_release_events",
    "retrain_schedules",
    "retrain_jobs",
    "servers",
}


def test_there_is_exactly_one_head() -> None:
    script = ScriptDirectory.from_config(alembic_config())
    assert len(script.get_heads()) == 1
    assert script.get_heads() == [head_revision()]
    # Every revision chains back to the base: no orphaned branch.
    assert list(script.walk_revisions())[-1].down_revision is None


def test_models_match_the_migrations(database_url: str) -> None:
    upgrade_database(database_url)
    engine = create_database_engine(database_url)
    try:
        with engine.connect() as connection:
            context = MigrationContext.configure(connection, opts={"compare_type": True})
            diff = compare_metadata(context, Base.metadata)
    finally:
        engine.dispose()
    assert diff == [], f"models and migrations differ; write a migration: {diff}"


def _seed(url: str) -> uuid.UUID:
    """One of every row kind, through the real repositories."""
    with Database.open(url) as db, db.transaction() as tx:
        alice = create_operator(tx, "alice")
        device = register_device(tx, kind="vr_hands", name="quest3", operator_id=alice.id)
        session = create_session(
            tx,
            task="stack",
            robot="panda",
            mode="corrective",
            operator_id=alice.id,
            device_id=device.id,
            seed=3,
        )
        key = create_api_key(tx, name="alice", role="operator", digest="0" * 64)
        set_session_creator(tx, session.id, key.id)
        policy = register_policy_version(tx, kind="task:stack", checkpoint_key="ckpt/1.pt")
        episode = create_episode(tx, session.id, seed=3, reset_options={"cube": [0.1, 0.2]})
        append_control_segment(
            tx,
            episode.id,
            source="policy:task",
            trigger="manual",
            start_step=0,
            policy_version_id=policy.id,
        )
        append_control_segment(
            tx, episode.id, source="human:correction", trigger="takeover:motion", start_step=12
        )
        append_event(
            tx, kind="failure", episode_id=episode.id, step=11, payload={"reason": "object_dropped"}
        )
        finish_episode(tx, episode.id, status="succeeded", step_count=40)
        dataset = create_dataset(
            tx,
            "corrections",
            episode_filter=EpisodeFilter(control_source=ControlSource.HUMAN_CORRECTION),
        )
        create_training_run(
            tx, policy_kind="task:stack", dataset_id=dataset.id, base_version_id=policy.id
        )
        return episode.id


def test_upgrade_downgrade_upgrade_round_trip_on_seeded_data(database_url: str) -> None:
    upgrade_database(database_url)
    episode_id = _seed(database_url)
    assert tables(database_url) == TABLES

    assert downgrade_database(database_url, "base") is None
    assert tables(database_url) == set()  # every table dropped, foreign keys and all

    assert upgrade_database(database_url) == head_revision()
    assert tables(database_url) == TABLES
    # The schema is fully usable again: the same seed goes in, constraints intact.
    again = _seed(database_url)
    assert again != episode_id
    with Database.open(database_url) as db, db.read() as tx:
        episodes = list_episodes(tx, EpisodeFilter(control_source="human:correction"))  # type: ignore[arg-type]
        assert [e.id for e in episodes] == [again]
        assert tx.execute(text("SELECT count(*) FROM dataset_episodes")).scalar() == 1
    assert current_revision(database_url) == head_revision()


BROKEN_REVISION = """
import sqlalchemy as sa
from alembic import op

revision = "9999"
down_revision = "{head}"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table("half_done", sa.Column("id", sa.Integer, primary_key=True))
    raise RuntimeError("migration bug")


def downgrade() -> None:
    op.drop_table("half_done")
"""


def test_a_failing_upgrade_changes_nothing(database_url: str, tmp_path: Path) -> None:
    # A copy of the real scripts plus a revision that fails halfway: the whole upgrade, from an
    # empty database, must roll back as one transaction on both backends.
    scripts = tmp_path / "migrations"
    shutil.copytree(MIGRATIONS_DIR, scripts, ignore=shutil.ignore_patterns("__pycache__"))
    (scripts / "versions" / "9999_broken.py").write_text(
        BROKEN_REVISION.format(head=head_revision())
    )
    config = alembic_config(database_url)
    config.set_main_option("script_location", str(scripts))
    with pytest.raises(RuntimeError, match="migration bug"):
        command.upgrade(config, "head")
    assert tables(database_url) == set()
    assert current_revision(database_url) is None
