"""The episode selection the list, the statistics and the downloads share: one set of query
parameters, turned into `storage.db.EpisodeFilter`.

Every parameter is an `EpisodeFilter` field of the same name (docs there), so the episodes a
query string selects here are the ones ``tandem export`` and a dataset freeze select with the
same values. An operator key's selection is narrowed to its own operator (`Principal`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import Depends, Query

from protocol.vocabulary import EVENT_KIND_PATTERN, ControlSource, EpisodeStatus
from server.api.errors import invalid
from server.api.params import (
    ModeName,
    OperatorFilter,
    RobotName,
    SessionIdFilter,
    StartedAfter,
    StartedBefore,
    TaskName,
    matching,
)
from server.auth.principal import Principal
from storage.db import EpisodeFilter, Excluded
from storage.db.filters import QUALITY_FLAGS
from storage.errors import InvalidValueError

STATUSES = ", ".join(EpisodeStatus)
_ONE_STATUS = f" *(?:{'|'.join(EpisodeStatus)}) *"
STATUS_LIST = f"^{_ONE_STATUS}(?:,{_ONE_STATUS})*$"
"""Comma-separated episode statuses (one at least)."""
_ONE_TAG = "[a-z0-9][a-z0-9_.:-]{0,63}"
TAG_LIST = f"^{_ONE_TAG}(?:,{_ONE_TAG}){{0,31}}$"
_ONE_FLAG = f"(?:{'|'.join(QUALITY_FLAGS)})"
FLAG_LIST = f"^{_ONE_FLAG}(?:,{_ONE_FLAG})*$"
POLICY_LABEL = rf"^{EVENT_KIND_PATTERN.pattern}@[1-9][0-9]{{0,8}}$"
"""``kind@version``: a policy kind is an identifier (`protocol.vocabulary.EVENT_KIND_PATTERN`)."""
REASON_PATTERN = r"^[^\x00]*[^\s\x00][^\x00]*$"

Share = Annotated[float | None, Query(ge=0, le=1)]
Count = Annotated[int | None, Query(ge=0, le=2**31 - 1)]


@dataclass(frozen=True)
class Selection:
    """The filter values given (`EpisodeFilter.from_mapping` keys)."""

    values: dict[str, Any]

    def criteria(self, principal: Principal, **page: Any) -> EpisodeFilter:
        values = {**self.values, "operator": principal.listing_operator(
            self.values.get("operator")), **page}
        try:
            return EpisodeFilter.from_mapping({k: v for k, v in values.items()
                                               if v is not None})
        except InvalidValueError as exc:
            raise invalid(["query"], str(exc)) from None


def episode_selection(
    task: TaskName | None = None,
    robot: RobotName | None = None,
    mode: ModeName | None = None,
    operator: OperatorFilter = None,
    session_id: SessionIdFilter = None,
    status: Annotated[str | None, Query(
        json_schema_extra={"pattern": STATUS_LIST},
        description=f"Any of these statuses, comma-separated: {STATUSES}."
    ), matching(STATUS_LIST, f"comma-separated statuses of {STATUSES}")] = None,
    control_source: Annotated[ControlSource | None, Query(
        description="Only episodes with at least one control segment of this source, "
                    "overall or as the arm's or the hand's source (`human:correction`: the "
                    "DAgger corrections; `policy:hand`: the copilot's hand policy)."
    )] = None,
    started_after: StartedAfter = None,
    started_before: StartedBefore = None,
    excluded: Annotated[Excluded, Query(
        description="Episodes a reviewer tagged `exclude`: `omit` (the default, as for "
                    "exports and dataset freezes), `include` or `only`.")] = Excluded.OMIT,
    rewound: Annotated[Excluded, Query(
        description="Branches a rewind abandoned (status `rewound`, or an episode another was "
                    "rewound from): `omit` (the default, as for exports, dataset freezes and "
                    "training reads), `include` or `only`; a `status` naming `rewound` lists "
                    "those.")] = Excluded.OMIT,
    tags: Annotated[str | None, Query(
        json_schema_extra={"pattern": TAG_LIST},
        description="Only episodes carrying every one of these review tags, comma-separated."
    ), matching(TAG_LIST, "comma-separated tags (a-z, 0-9, '_.:-')")] = None,
    failure_reason: Annotated[str | None, Query(
        min_length=1, max_length=128, json_schema_extra={"pattern": REASON_PATTERN},
        description="Only episodes a reviewer gave this failure reason."
    ), matching(REASON_PATTERN, "a failure reason (not blank)")] = None,
    quality_flags: Annotated[str | None, Query(
        json_schema_extra={"pattern": FLAG_LIST},
        description=f"Only episodes on which every one of these quality flags was raised, "
                    f"comma-separated: {', '.join(QUALITY_FLAGS)}."
    ), matching(FLAG_LIST, f"comma-separated flags of {', '.join(QUALITY_FLAGS)}")] = None,
    policy_version: Annotated[str | None, Query(
        json_schema_extra={"pattern": POLICY_LABEL},
        description="Only episodes a segment of which this policy version drove: "
                    "`kind@version`, e.g. `grasp@3`."
    ), matching(POLICY_LABEL, "kind@version, e.g. grasp@3")] = None,
    min_interventions: Annotated[Count, Query(
        description="At least this many hand-overs to a human source (inclusive).")] = None,
    max_interventions: Annotated[Count, Query(
        description="At most this many hand-overs to a human source (inclusive; not below "
                    "`min_interventions`).")] = None,
    min_human_share: Annotated[Share, Query(
        description="At least this share (0-1) of steps driven by a human source.")] = None,
    max_human_share: Annotated[Share, Query(
        description="At most this share (0-1) of steps driven by a human source (not "
                    "below `min_human_share`).")] = None,
) -> Selection:
    if started_after is not None and started_before is not None \
            and started_after >= started_before:
        raise invalid(["query", "started_before"],
                      f"started_before ({started_before.isoformat()}) must be after "
                      f"started_after ({started_after.isoformat()})")
    for low, high, name in ((min_interventions, max_interventions, "max_interventions"),
                            (min_human_share, max_human_share, "max_human_share")):
        if low is not None and high is not None and low > high:
            raise invalid(["query", name], f"{name} ({high}) must not be below the minimum "
                                           f"({low})")
    values = {"task": task, "robot": robot, "mode": mode, "operator": operator,
              "session_id": session_id, "status": status, "control_source": control_source,
              "started_after": started_after, "started_before": started_before,
              "excluded": excluded, "rewound": rewound, "tags": tags,
              "failure_reason": failure_reason,
              "quality_flags": quality_flags, "policy_version": policy_version,
              "min_interventions": min_interventions, "max_interventions": max_interventions,
              "min_human_share": min_human_share, "max_human_share": max_human_share}
    return Selection(values)


EpisodeSelection = Annotated[Selection, Depends(episode_selection)]


def visible_to(selection: Selection, principal: Principal) -> bool:
    """Whether this caller may be shown anything of the selection (an operator key asking for
    another operator's episodes is shown none)."""
    return principal.may_list(selection.values.get("operator"))
