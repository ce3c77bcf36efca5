"""REST request and response bodies (their JSON Schemas are what `/openapi.json` publishes)."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

from protocol.limits import MAX_EPISODE_INDEX, MAX_REWIND_S
from protocol.vocabulary import LIVE_SESSION_STATUSES, EpisodeStatus, SessionStatus
from server.api.params import MAX_NAME_LENGTH, NAME_PATTERN, Seed, check_name
from server.arbiter import (
    ASSISTED_MODES,
    AVAILABLE_MODES,
    HAND_POLICY_MODES,
    PLANNED_MODES,
    TASK_POLICY_MODES,
)
from server.catalog import DEFAULT_ROBOT, ROBOTS, TASKS
from server.task_objects import OBJECT_SPLITS
from server.worker.copilot.loading import HAND_POLICIES, LEARNED
from sim.pointcloud import MAX_CAMERA_JITTER
from sim.robots.fingertips import DEXTEROUS_ROBOTS

# The old name of protocol.vocabulary.LIVE_SESSION_STATUSES (server.sessions.session uses it).
LIVE_STATUSES = LIVE_SESSION_STATUSES


def _one_of(kind: str, value: str, valid: tuple[str, ...]) -> str:
    if value not in valid:
        raise ValueError(f"unknown {kind} {value!r}; valid {kind}s: {', '.join(valid)}")
    return value


def _known_split(value: str | None) -> str | None:
    return None if value is None else _one_of("object_split", value, OBJECT_SPLITS)


OptionalObjectSplit = Annotated[str | None, AfterValidator(_known_split),
                                Field(json_schema_extra={"enum": [*OBJECT_SPLITS, None]})]
"""An object split name (train | held_out), or None for the default."""


def _enum(values: tuple[str, ...]) -> dict[str, Any]:
    """The schema's ``enum`` for a name field whose validator (with its message listing the
    valid names) does the checking."""
    return {"enum": list(values)}


class SessionCreate(BaseModel):
    # strict: ``"0.1"`` is no jitter nor ``true`` a seed (what the schema's types say).
    model_config = ConfigDict(extra="forbid", strict=True)

    task: str = Field(description=f"One of: {', '.join(TASKS)}.", json_schema_extra=_enum(TASKS))
    robot: str = Field(DEFAULT_ROBOT, description=f"One of: {', '.join(ROBOTS)}.",
                       json_schema_extra=_enum(ROBOTS))
    mode: str = Field("teleop", description=f"One of: {', '.join(AVAILABLE_MODES)}. The assisted "
                                            "modes need a robot the grasp policy exists for; "
                                            "copilot a robot with a dexterous hand; autonomy "
                                            "a task policy for the task and robot.",
                      json_schema_extra=_enum(AVAILABLE_MODES))
    hand_policy: str | None = Field(
        None, description=f"copilot only: the hand policy, one of {', '.join(HAND_POLICIES)} "
                          "(default: learned, the promoted hand version).",
        json_schema_extra={"enum": [*HAND_POLICIES, None]})
    operator: Annotated[str | None, AfterValidator(check_name)] = Field(
        None, min_length=1, max_length=MAX_NAME_LENGTH, json_schema_extra={"pattern": NAME_PATTERN},
        description="Operator name, for the index (not blank).")
    seed: Seed = Field(0, description="Episode i resets with seed + i.")
    object_split: OptionalObjectSplit = Field(
        None, description="Object split every episode's target is drawn from unless a reset "
                          "names one: train | held_out (default: train).")
    camera_jitter: float = Field(
        0.0, ge=0.0, le=MAX_CAMERA_JITTER,
        description="Metres: re-mount the depth camera near its spot at every episode, drawn "
                    "from the episode's seed (eye up to this far along each axis, the point it "
                    "looks at half as far), as when a lab moves and re-calibrates its camera. "
                    "Each recording keeps the camera pose. 0: the camera stays put.")
    autonomy: dict[str, bool | int | float] | None = Field(
        None, description="autonomy only: detector settings in place of the defaults, by the "
                          "names of server.worker.autonomy.config.AutonomyConfig (e.g. "
                          '{"uncertainty_threshold": 0.05}; {"detectors": false}: no detector '
                          "hands over, as an evaluation's interventions-off arm runs).")

    @field_validator("task")
    @classmethod
    def _known_task(cls, value: str) -> str:
        return _one_of("task", value, TASKS)

    @field_validator("robot")
    @classmethod
    def _known_robot(cls, value: str) -> str:
        return _one_of("robot", value, ROBOTS)

    @field_validator("mode")
    @classmethod
    def _available_mode(cls, value: str) -> str:
        if value in PLANNED_MODES:
            raise ValueError(
                f"mode {value!r} is not available yet; "
                f"available modes: {', '.join(AVAILABLE_MODES)}"
            )
        return _one_of("mode", value, AVAILABLE_MODES)

    @field_validator("hand_policy")
    @classmethod
    def _known_hand_policy(cls, value: str | None) -> str | None:
        if value is not None and value not in HAND_POLICIES:
            raise ValueError(f"unknown hand_policy {value!r}; valid hand policies: "
                             f"{', '.join(HAND_POLICIES)}")
        return value

    @model_validator(mode="after")
    def _assisted_mode_has_a_grasp_policy(self) -> SessionCreate:
        from server.worker.assist.loading import GRASP_ROBOTS

        if self.mode in ASSISTED_MODES and self.robot not in GRASP_ROBOTS:
            raise ValueError(f"mode {self.mode!r} needs a grasp policy, which exists for robot "
                             f"{', '.join(GRASP_ROBOTS)}, not {self.robot!r}")
        return self

    @model_validator(mode="after")
    def _hand_policy_mode_has_a_dexterous_hand(self) -> SessionCreate:
        if self.mode in HAND_POLICY_MODES and self.robot not in DEXTEROUS_ROBOTS:
            # A gripper has no fingertips to sense and no fingers to close one by one.
            raise ValueError(f"mode {self.mode!r} needs a dexterous hand with fingertip contact "
                             f"sensing for its hand policy, which robot "
                             f"{', '.join(DEXTEROUS_ROBOTS)} has, not {self.robot!r}")
        if self.hand_policy is not None and self.mode not in HAND_POLICY_MODES:
            raise ValueError(f"hand_policy is for mode {', '.join(HAND_POLICY_MODES)}, not "
                             f"{self.mode!r}")
        return self

    @model_validator(mode="after")
    def _task_policy_mode_has_a_task_policy_robot(self) -> SessionCreate:
        from server.worker.autonomy.loading import TASK_POLICY_ROBOTS

        if self.mode in TASK_POLICY_MODES and self.robot not in TASK_POLICY_ROBOTS:
            raise ValueError(f"mode {self.mode!r} runs a task policy, which is trained for robot "
                             f"{', '.join(TASK_POLICY_ROBOTS)} (arm and dexterous hand), not "
                             f"{self.robot!r}")
        return self

    @model_validator(mode="after")
    def _autonomy_settings_are_known(self) -> SessionCreate:
        from server.worker.autonomy.config import autonomy_config

        if self.autonomy is not None:
            if self.mode not in TASK_POLICY_MODES:
                raise ValueError(f"autonomy settings are for mode "
                                 f"{', '.join(TASK_POLICY_MODES)}, not {self.mode!r}")
            autonomy_config(self.autonomy)
        return self

    @property
    def session_hand_policy(self) -> str:
        """The hand policy a session of this request runs (copilot; learned by default)."""
        return self.hand_policy or LEARNED


class ResetRequest(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    seed: Seed | None = Field(None, description="Seed of the next episode; default: session "
                                                "seed + index.")
    object: str | None = Field(None, min_length=1, max_length=MAX_NAME_LENGTH,
                               description="Target object id of the next episode, from the "
                                           "task's object set (default: drawn with the seed).")
    object_split: OptionalObjectSplit = Field(
        None, description="Object split the next episode's target is drawn from: train | "
                          "held_out (default: train).")


class RewindRequest(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    seconds: float = Field(gt=0, le=MAX_REWIND_S, allow_inf_nan=False,
                           description="How far back from now: the episode goes back to the "
                                       "state round(seconds x control rate) steps ago. What a "
                                       "session can reach is its worker's buffer "
                                       "(TANDEM_REWIND_BUFFER_S, 30 s) within the current "
                                       "episode; a 422 beyond it names the valid range.")
    episode: int | None = Field(None, ge=0, le=MAX_EPISODE_INDEX,
                                description="The episode meant (default: the current one); "
                                            "another one is a 422 naming the current one.")


class RewoundFrom(BaseModel):
    """Where a branch a rewind started comes from."""

    model_config = ConfigDict(from_attributes=True)

    episode: int = Field(description="Index of the episode it continues (ended `rewound`, or "
                                     "ended otherwise and rewound afterwards).")
    episode_id: str = Field(description="That episode's recording id.")
    step: int = Field(description="Its step whose recorded state this branch starts from.")
    sim_time: float | None = Field(description="The simulated time there; null for a session "
                                               "of an earlier run (the index does not keep it).")


class EpisodeOut(BaseModel):
    """An episode of a session's detail: this server's live record of it, or for a session of
    an earlier run what the index holds; `GET /api/v1/episodes` lists `IndexedEpisode`s."""

    index: int
    seed: int | None = Field(description="None only in an index row written without one.")
    status: EpisodeStatus
    reason: str | None = None
    steps: int = 0
    reset_options: dict[str, Any] = Field(default_factory=dict,
                                          description="What the episode was reset with, e.g. "
                                                      "object_id / object_split.")
    started_at: datetime
    ended_at: datetime | None = None
    sim_time: float | None = Field(None, description="Simulated seconds, once it ended.")
    rewound_from: RewoundFrom | None = Field(None, description="A branch a rewind started: the "
                                                               "episode and step it continues.")


class WorkerOut(BaseModel):
    pid: int | None
    alive: bool
    exit_code: int | None = None
    startup_s: float | None = None
    loop: dict[str, Any] | None = Field(None, description="Latest loop report of the worker.")


class SessionOut(BaseModel):
    id: str = Field(json_schema_extra={"format": "uuid"})
    task: str
    robot: str
    mode: str
    operator: str | None
    seed: int | None = Field(description="None only in an index row written without one.")
    status: SessionStatus
    failure: str | None = None
    created_at: datetime
    ended_at: datetime | None = None
    control_hz: float
    operator_connected: bool
    episode: int | None = Field(None, description="Index of the current episode.")
    episodes_count: int


class SessionDetail(SessionOut):
    episodes: list[EpisodeOut]
    worker: WorkerOut | None = Field(description="None for a session of an earlier server run.")


class SessionCreated(SessionOut):
    operator_token: str = Field(description="Operator join token: send it in hello.token or as "
                                            "`Authorization: Bearer`. Shown only once.")
    operator_url: str = Field(description="WebSocket path for the operator connection.")
    websocket_url: str = Field(description="The operator connection's absolute WebSocket URL "
                                           "on the server that runs the session (with several "
                                           "servers, connect there: TANDEM_PUBLIC_URL).")
    server_id: str = Field(description="The server that runs the session.")


class SessionPage(BaseModel):
    items: list[SessionOut]
    total: int
    limit: int
    offset: int
    next_cursor: str | None = Field(
        None, description="Pass as `cursor` for the page after this one (same filters); null "
                          "on the last page.")
