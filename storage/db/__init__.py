"""The database index: models, engine, repositories, schema upgrades.

What the server calls (all blocking; run them off the event loop)::

    url = resolve_database_url(settings.database_url, settings.data_dir)
    upgrade_database(url)                       # on start, idempotent
    db = Database.open(url)
    with db.transaction() as tx:                # commit on success, roll back on error
        ...repository functions below, each taking ``tx`` first...

Repository functions flush but never commit and raise only :class:`storage.errors.StorageError`
subclasses on bad input, missing rows, conflicts and invalid state transitions.
"""

from storage.db.calibration import (
    Calibration,
    CalibrationRecord,
    get_calibration,
    save_calibration,
)
from storage.db.control import (
    append_control_segment,
    append_event,
    current_control_segment,
    list_control_segments,
    list_events,
)
from storage.db.cursor import Cursor, decode_cursor
from storage.db.database import Database, Transaction
from storage.db.datasets import (
    add_episodes,
    create_dataset,
    dataset_episode_ids,
    get_dataset,
    get_dataset_by_name,
    list_datasets,
)
from storage.db.engine import (
    create_database_engine,
    normalize_database_url,
    resolve_database_url,
    sqlite_url_for,
)
from storage.db.episodes import (
    InterruptedRows,
    count_episodes,
    create_episode,
    finish_episode,
    get_episode,
    list_episodes,
    mark_episode_interrupted,
    mark_unfinished_interrupted,
)
from storage.db.filters import EpisodeFilter, Excluded, SessionFilter
from storage.db.ids import new_id
from storage.db.keys import (
    ApiKey,
    SessionCreator,
    count_api_keys,
    create_api_key,
    find_api_key,
    get_api_key,
    list_api_keys,
    revoke_api_key,
    session_creator,
    set_session_creator,
    touch_api_key,
)
from storage.db.migrate import (
    current_revision,
    downgrade_database,
    head_revision,
    require_current_schema,
    upgrade_database,
)
from storage.db.models import (
    CollectionSession,
    ControlSegment,
    Dataset,
    DatasetEpisode,
    Device,
    EpisodeRow,
    EventRow,
    Operator,
    PolicyVersion,
    TrainingRun,
)
from storage.db.operators import (
    create_operator,
    ensure_operator,
    get_device,
    get_operator,
    get_operator_by_name,
    list_devices,
    list_operators,
    register_device,
)
from storage.db.policies import (
    find_policy_version,
    get_latest_policy_version,
    get_policy_version,
    list_policy_versions,
    register_policy_version,
)
from storage.db.quality import Flag, episode_flags, get_quality, save_quality
from storage.db.release_models import (
    PolicyRelease,
    PolicyReleaseEvent,
    RetrainJob,
    RetrainSchedule,
)
from storage.db.review import (
    Review,
    add_span,
    delete_span,
    episode_tags,
    get_review,
    set_review,
)
from storage.db.review_models import (
    EXCLUDE_TAG,
    EpisodeQuality,
    EpisodeQualityFlag,
    EpisodeReview,
    EpisodeSpan,
    EpisodeTag,
)
from storage.db.server_models import SessionServer
from storage.db.servers import (
    ReapedServer,
    Renewal,
    get_server,
    lease_alive,
    list_servers,
    reap_expired_servers,
    register_server,
    renew_lease,
    stop_server,
)
from storage.db.sessions import (
    count_sessions,
    create_session,
    get_session,
    list_sessions,
    session_operator_name,
    set_session_status,
)
from storage.db.training import (
    create_training_run,
    finish_training_run,
    get_training_run,
    list_training_runs,
    start_training_run,
)
from storage.db.vocabulary import (
    ControlSource,
    EpisodeOutcome,
    EpisodeStatus,
    EventKind,
    SessionStatus,
    TrainingRunStatus,
    validate_trigger,
)

__all__ = [
    "ReapedServer",
    "Renewal",
    "SessionServer",
    "get_server",
    "lease_alive",
    "list_servers",
    "reap_expired_servers",
    "register_server",
    "renew_lease",
    "stop_server",
    "EXCLUDE_TAG",
    "Cursor",
    "EpisodeQuality",
    "EpisodeQualityFlag",
    "EpisodeReview",
    "EpisodeSpan",
    "EpisodeTag",
    "Excluded",
    "Flag",
    "Review",
    "add_span",
    "decode_cursor",
    "delete_span",
    "episode_flags",
    "episode_tags",
    "get_quality",
    "get_review",
    "save_quality",
    "set_review",
    "ApiKey",
    "PolicyRelease",
    "PolicyReleaseEvent",
    "RetrainJob",
    "RetrainSchedule",
    "SessionCreator",
    "Calibration",
    "CalibrationRecord",
    "CollectionSession",
    "ControlSegment",
    "ControlSource",
    "Database",
    "Dataset",
    "DatasetEpisode",
    "Device",
    "EpisodeRow",
    "EpisodeFilter",
    "EpisodeOutcome",
    "EpisodeStatus",
    "EventRow",
    "EventKind",
    "InterruptedRows",
    "Operator",
    "PolicyVersion",
    "SessionFilter",
    "SessionStatus",
    "TrainingRun",
    "TrainingRunStatus",
    "Transaction",
    "add_episodes",
    "append_control_segment",
    "append_event",
    "count_api_keys",
    "count_episodes",
    "count_sessions",
    "create_database_engine",
    "create_api_key",
    "create_dataset",
    "create_episode",
    "create_operator",
    "create_session",
    "create_training_run",
    "current_control_segment",
    "current_revision",
    "dataset_episode_ids",
    "downgrade_database",
    "ensure_operator",
    "find_api_key",
    "find_policy_version",
    "finish_episode",
    "finish_training_run",
    "get_api_key",
    "get_calibration",
    "get_dataset",
    "get_dataset_by_name",
    "get_device",
    "get_episode",
    "get_latest_policy_version",
    "get_operator",
    "get_operator_by_name",
    "get_policy_version",
    "get_session",
    "get_training_run",
    "head_revision",
    "list_api_keys",
    "list_control_segments",
    "list_datasets",
    "list_devices",
    "list_episodes",
    "list_events",
    "list_operators",
    "list_policy_versions",
    "list_sessions",
    "list_training_runs",
    "mark_episode_interrupted",
    "mark_unfinished_interrupted",
    "new_id",
    "normalize_database_url",
    "register_device",
    "register_policy_version",
    "require_current_schema",
    "resolve_database_url",
    "revoke_api_key",
    "save_calibration",
    "session_creator",
    "session_operator_name",
    "set_session_creator",
    "set_session_status",
    "sqlite_url_for",
    "start_training_run",
    "touch_api_key",
    "upgrade_database",
    "validate_trigger",
]
