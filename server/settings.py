"""The server's one settings object, read from ``TANDEM_*`` environment variables.

Every knob of the server lives here so that `tandem serve`, the tests and the benchmarks configure
the same thing the same way. Nested limits use ``__``: ``TANDEM_LIMITS__STALE_INPUT_MS=150``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from protocol import Limits
from storage.recording.quality import QualityThresholds

_PROTOCOL_DEFAULTS = Limits()


class LimitSettings(BaseModel):
    """The protocol limits in force (defaults: `protocol.Limits`), announced in ``welcome``."""

    model_config = ConfigDict(extra="forbid")

    max_message_bytes: int = Field(_PROTOCOL_DEFAULTS.max_message_bytes, gt=0)
    max_messages_per_s: float = Field(_PROTOCOL_DEFAULTS.max_messages_per_s, gt=0)
    burst: int = Field(_PROTOCOL_DEFAULTS.burst, gt=0)
    rate_violations_before_close: int = Field(_PROTOCOL_DEFAULTS.rate_violations_before_close, gt=0)
    malformed_before_close: int = Field(_PROTOCOL_DEFAULTS.malformed_before_close, gt=0)
    stale_input_ms: float = Field(_PROTOCOL_DEFAULTS.stale_input_ms, gt=0)
    resume_grace_s: float = Field(_PROTOCOL_DEFAULTS.resume_grace_s, ge=0)
    hello_timeout_s: float = Field(_PROTOCOL_DEFAULTS.hello_timeout_s, gt=0)
    ping_interval_s: float = Field(_PROTOCOL_DEFAULTS.ping_interval_s, gt=0)

    def to_limits(self) -> Limits:
        return Limits(**self.model_dump())


class QualitySettings(BaseModel):
    """Thresholds of the quality flags computed when an episode's recording closes
    (`storage.recording.quality`; ``TANDEM_QUALITY__MOTIONLESS_S=5``)."""

    model_config = ConfigDict(extra="forbid")

    motionless_s: float = Field(QualityThresholds.motionless_s, gt=0)
    """``motionless``: at least this long (simulated seconds) without a joint moving..."""
    motionless_rad: float = Field(QualityThresholds.motionless_rad, gt=0)
    """...more than this per step."""
    jerk_rad: float = Field(QualityThresholds.jerk_rad, gt=0)
    """``jerky``: an action component changes by more than this from one step to the next."""
    input_gap_s: float = Field(QualityThresholds.input_gap_s, gt=0)
    """``input_gap``: a person drives on a sample older than this (wall seconds)."""
    overrun_factor: float = Field(QualityThresholds.overrun_factor, gt=1)
    """``loop_overrun``: a step more than this many control periods after the previous one."""

    def to_thresholds(self) -> QualityThresholds:
        return QualityThresholds(**self.model_dump())


def _seed_range(text: str) -> list[int]:
    """``A-B`` (inclusive) and/or ``a,b,c``."""
    seeds: list[int] = []
    for part in text.split(","):
        low, _, high = part.strip().partition("-")
        seeds += list(range(int(low), int(high or low) + 1))
    return seeds


class RetrainSettings(BaseModel):
    """Scheduled retraining and its promotion gate (``TANDEM_RETRAIN__...``).

    The gate runs each new version and the promoted one autonomously (interventions off) on the
    same `gate_seeds` and promotes the new one only if its success rate is at least the
    promoted one's minus `gate_margin` (`server.retraining.gate`). Those seeds must never be
    trained on: a job leaves episodes recorded on them out of its dataset."""

    model_config = ConfigDict(extra="forbid")

    scheduler: bool = True
    """Run the scheduler in this server: evaluate the schedules' triggers, claim queued jobs and
    run them (each in a process of its own). Servers sharing a database may all run it: each
    job runs once."""
    run_jobs: bool = True
    """Whether this process's scheduler claims and runs jobs (False: it only queues them, for
    trainer hosts running `tandem retraining worker` to claim)."""
    poll_s: float = Field(5.0, gt=0)
    """How often the scheduler looks at triggers, queued jobs and its own jobs' processes."""
    stale_after_s: float = Field(60.0, gt=0)
    """A running job whose server has not stamped it for this long is failed: its server is
    gone (a server on the same host whose process is dead is known at once)."""
    command: list[str] = Field(default_factory=lambda: ["{python}", "-m", "server.cli",
                                                         "retrain"])
    """The retraining command a job runs (``{python}``: this interpreter); it gets ``--task``,
    ``--dataset`` and the job's ``retrain_args``, prints ``progress <done>/<total> <text>``
    lines and, last, a JSON object naming the version it registered."""
    gate_seeds: Annotated[list[int], NoDecode] = Field(
        default_factory=lambda: _seed_range("23000-23099"))
    """Gate seeds (``A-B`` or ``a,b,c``): none of the demonstration (20000s), tuning (21000s)
    or report (22000s) seeds of `policies.task.constants`. A hundred: two versions a few
    points apart differ on only ~10 of 50 seeds, too few for the paired rule to tell them."""
    gate_margin: float = Field(0.0, ge=0, le=1)
    """How much lower a new version's gate success rate may be and still be promoted."""
    gate_max_steps: int = Field(600, gt=0)
    """Step limit of one gate episode (600: 30 s at 20 Hz, as `tandem eval policy`)."""
    gate_grasp_handoff: bool = True
    """The gate runs both versions as autonomy sessions run them by default: handing their
    grasps to the promoted grasp policy (`AutonomyConfig.grasp_handoff`); False: the task
    policy grasps itself, as sessions created with ``grasp_handoff: false`` run it."""

    @field_validator("gate_seeds", mode="before")
    @classmethod
    def _parse_seeds(cls, value: object) -> object:
        if isinstance(value, str):
            try:
                return _seed_range(value)
            except ValueError:
                raise ValueError(f"gate seeds are A-B or a,b,c; not {value!r}") from None
        return value


class TandemSettings(BaseSettings):
    """Configuration of `tandem serve`. Every field maps to ``TANDEM_<FIELD>``."""

    model_config = SettingsConfigDict(
        env_prefix="TANDEM_", env_nested_delimiter="__", extra="ignore", validate_default=True
    )

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    data_dir: Path = Field(default_factory=lambda: Path.cwd() / ".tandem" / "data")
    database_url: str | None = None
    """SQLAlchemy URL; default: SQLite file ``<data_dir>/tandem.db``."""
    object_store_url: str | None = None
    """Local directory or ``s3://bucket/prefix``; default: the data directory itself, so a
    recording's key ``recordings/<session>/<episode>.mcap`` is the file the worker wrote."""
    limits: LimitSettings = Field(default_factory=LimitSettings)
    retrain: RetrainSettings = Field(default_factory=RetrainSettings)
    quality: QualitySettings = Field(default_factory=QualitySettings)

    max_live_sessions: int = Field(8, gt=0)
    """Live session workers at most; each one is a process stepping physics."""
    worker_start_timeout_s: float = Field(120.0, gt=0)
    """Spawning a worker imports ManiSkill/SAPIEN/torch and builds the scene: seconds on a busy
    box."""
    worker_start_method: Literal["forkserver", "spawn"] = "forkserver"
    """How session workers start (`server.worker.handle`): ``forkserver`` forks each from one
    process that imported torch, SAPIEN and ManiSkill once (the workers share those pages:
    less memory and a faster start per session); ``spawn`` starts each from a fresh
    interpreter."""
    worker_stop_timeout_s: float = Field(10.0, gt=0)
    worker_stall_timeout_s: float = Field(15.0, gt=0)
    """A ready worker that sends nothing for this long (it reports every second) is killed and
    its session failed: a hung loop must not look like a live robot."""
    episode_time_limit_s: float = Field(180.0, gt=0)
    """Sim-time limit of one episode; reaching it ends the episode as failed (``timeout``)."""
    record: bool = True
    """Write per-step recordings (needs `storage.recording`)."""
    record_points: int = Field(512, ge=0)
    """Object points stored per recorded step (0 disables point clouds in recordings)."""
    record_points_every: int = Field(1, gt=0)
    """Store the point cloud every k-th step (it is the most expensive part of a step record)."""
    rewind_buffer_s: float = Field(30.0, ge=0, le=600)
    """How far back an operator can rewind an episode: each worker keeps the env states of this
    many seconds of recent steps (a few kB each; `server.worker.rewind`). 0 turns rewinding off."""
    switch_threshold: float = Field(0.9, gt=0, lt=1)
    """``assist-neural``: the switcher hands over at the first frame whose probability exceeds
    this. 0.9 is Neural Teleop's rule (`policies.switcher.detector.DEFAULT_THRESHOLD`); a lab
    whose switcher peaks lower on its own recordings can calibrate it on their held-out part
    (`tandem eval switcher --thresholds`). Every episode's ``episode_start`` event records it."""
    log_level: str = "info"

    secret: SecretStr | None = None
    """The server secret the API keys' digests are keyed with (HMAC-SHA256), 32 characters at
    least. Unset: a random one is generated on first start into ``<data_dir>/secret`` (readable
    by its owner only) and reused. Servers that share one database must share it."""
    dev: bool = False
    """Development mode: start even with a short or placeholder secret, or on a non-loopback
    address with no API key. Never on a shared network."""
    allowed_origins: Annotated[list[str], NoDecode] = Field(default_factory=list)
    """Web origins (``https://host:port``, comma-separated) whose pages may open the operator
    WebSocket besides the server's own; a client that sends no Origin (not a browser) may."""
    auth_failures_per_minute: int = Field(20, gt=0)
    """Bad API keys one client address may send in a minute; beyond that it gets 429 until the
    minute has passed."""

    # --- several servers sharing one database and object store (docs/deployment.md)
    server_id: str | None = Field(None, min_length=1, max_length=64)
    """This server's name among those sharing the database. Unset: one generated on first start
    into ``<data_dir>/server.id`` and reused, so a restarted server knows its own sessions."""
    public_url: str | None = None
    """Where clients reach THIS server (``https://host/servers/a``): session answers name its
    WebSocket URL, and other servers forward control calls for its sessions there. Unset:
    ``http://<host>:<port>`` as bound (loopback deployments)."""
    lease_s: float = Field(15.0, gt=0)
    """A server that has not renewed its lease for this long is taken for dead: another server
    marks its live sessions and running episodes ``interrupted``."""
    lease_renew_s: float = Field(5.0, gt=0)
    """How often a server renews its lease and looks for dead ones (so a dead server's sessions
    are interrupted within ``lease_s + lease_renew_s``)."""

    @field_validator("allowed_origins", mode="before")
    @classmethod
    def _split_origins(cls, value: object) -> object:
        if isinstance(value, str):
            return [origin.strip().rstrip("/") for origin in value.split(",") if origin.strip()]
        return value

    @model_validator(mode="after")
    def _fill_defaults(self) -> TandemSettings:
        self.data_dir = self.data_dir.expanduser().absolute()
        if self.database_url is None:
            self.database_url = f"sqlite:///{self.data_dir / 'tandem.db'}"
        if self.object_store_url is None:
            self.object_store_url = str(self.data_dir)
        if self.public_url is not None:
            self.public_url = self.public_url.rstrip("/")
        if self.lease_renew_s >= self.lease_s:
            raise ValueError(f"lease_renew_s ({self.lease_renew_s}) must be shorter than lease_s "
                             f"({self.lease_s}): a live server would lose its lease")
        return self

    @property
    def recordings_dir(self) -> Path:
        """Where workers write episode recordings while they run (local disk, always)."""
        return self.data_dir / "recordings"

    @property
    def protocol_limits(self) -> Limits:
        return self.limits.to_limits()
