"""The server's one settings object, read from ``TANDEM_*`` environment variables.

Every knob of the server lives here so that `tandem serve`, the tests and the benchmarks configure
the same thing the same way. Nested limits use ``__``: ``TANDEM_LIMITS__STALE_INPUT_MS=150``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from protocol import Limits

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

    max_live_sessions: int = Field(8, gt=0)
    """Live session workers at most; each one is a process stepping physics."""
    worker_start_timeout_s: float = Field(120.0, gt=0)
    """Spawning a worker imports ManiSkill/SAPIEN/torch and builds the scene: seconds on a busy
    box."""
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
        return self

    @property
    def recordings_dir(self) -> Path:
        """Where workers write episode recordings while they run (local disk, always)."""
        return self.data_dir / "recordings"

    @property
    def protocol_limits(self) -> Limits:
        return self.limits.to_limits()
