"""An episode as a rerun recording (``.rrd``), or streamed to a rerun viewer.

Three timelines: ``step`` (the episode step), ``sim_time`` and ``wall_time``. Entities:

- ``world/ee``, ``world/objects/<name>``: transforms (robot base frame) with a marker;
- ``world/points``: the object point cloud, coloured by who was in control;
- ``joints/qpos/<joint>``, ``joints/action/<i>``, ``joints/proposal/<i>``: scalars to plot;
- ``provenance/switch_prob``, ``provenance/intervention``, ``provenance/pre_intervention``
  (1 on the steps of a take-over's pre-intervention window), ``provenance/policy_uncertainty``,
  ``provenance/latency_ms``: scalars;
- ``provenance/control``: a text log line at every change of control source or trigger;
- ``events``: a text log line per recorded event.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from protocol.vocabulary import ControlSource
from storage.export.errors import ExportError, MissingDependencyError
from storage.recording.interventions import takeover_windows
from storage.recording.reader import iter_steps, read_events, read_recording_info
from storage.recording.step import is_intervention

APPLICATION_ID = "tandem_episode"
#: Point colours per control source (RGB), so a glance shows who drove.
SOURCE_COLOURS: dict[str, tuple[int, int, int]] = {
    ControlSource.HUMAN: (66, 135, 245),
    ControlSource.HUMAN_CORRECTION: (245, 166, 35),
    ControlSource.POLICY_GRASP: (46, 204, 113),
    ControlSource.POLICY_TASK: (155, 89, 182),
    ControlSource.HOLD: (149, 165, 166),
    ControlSource.POLICY_HAND: (26, 188, 156),
}


def _rerun() -> Any:
    try:
        import rerun as rr
    except ImportError as exc:  # pragma: no cover - rerun-sdk is a core dependency
        raise MissingDependencyError("the rerun export needs rerun-sdk") from exc
    return rr


def _quaternion_xyzw(pose: np.ndarray) -> list[float]:
    return [float(pose[4]), float(pose[5]), float(pose[6]), float(pose[3])]


def _log_episode(rec: Any, path: Path) -> int:
    rr = _rerun()
    info = read_recording_info(path)
    meta = info.meta
    rec.log("episode", rr.TextDocument(
        f"episode {meta.episode_id} — task {meta.task}, robot {meta.robot}, mode {meta.mode}, "
        f"seed {meta.seed}, outcome {info.outcome or 'unknown'}"), static=True)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    previous: tuple[str, str] | None = None
    count = 0
    events = read_events(path)
    windows = takeover_windows(events)  # the file is append-only: the events mark the window
    for step in iter_steps(path):
        rec.set_time("step", sequence=step.episode_step)
        rec.set_time("sim_time", duration=float(step.sim_time))
        rec.set_time("wall_time", timestamp=step.wall_time_ns * 1e-9)
        rec.log("world/ee", rr.Transform3D(translation=step.ee_pose[:3].tolist(),
                                           quaternion=rr.Quaternion(
                                               xyzw=_quaternion_xyzw(step.ee_pose))))
        rec.log("world/ee/marker", rr.Points3D([[0.0, 0.0, 0.0]], radii=0.01))
        for name, pose in step.object_poses.items():
            rec.log(f"world/objects/{name}", rr.Transform3D(
                translation=pose[:3].tolist(),
                quaternion=rr.Quaternion(xyzw=_quaternion_xyzw(pose))))
        if step.points is not None:
            colour = SOURCE_COLOURS.get(step.control_source, (255, 255, 255))
            rec.log("world/points", rr.Points3D(step.points, colors=colour, radii=0.002))
        names = meta.joint_names if len(meta.joint_names) == len(step.qpos) else [
            str(i) for i in range(len(step.qpos))]
        for name, value in zip(names, step.qpos, strict=True):
            rec.log(f"joints/qpos/{name}", rr.Scalars(float(value)))
        for i, value in enumerate(step.action):
            rec.log(f"joints/action/{i}", rr.Scalars(float(value)))
        if step.policy_proposal is not None:
            for i, value in enumerate(step.policy_proposal):
                rec.log(f"joints/proposal/{i}", rr.Scalars(float(value)))
        if step.switch_prob is not None:
            rec.log("provenance/switch_prob", rr.Scalars(float(step.switch_prob)))
        if step.latency_ms is not None:
            rec.log("provenance/latency_ms", rr.Scalars(float(step.latency_ms)))
        human = is_intervention(step.control_source)
        rec.log("provenance/intervention", rr.Scalars(1.0 if human else 0.0))
        before = any(start <= step.episode_step < end for start, end in windows)
        rec.log("provenance/pre_intervention", rr.Scalars(1.0 if before else 0.0))
        if step.policy_uncertainty is not None:
            rec.log("provenance/policy_uncertainty", rr.Scalars(float(step.policy_uncertainty)))
        if previous != (step.control_source, step.trigger):
            rec.log("provenance/control", rr.TextLog(
                f"{step.control_source} ({step.trigger})", level="INFO"))
            previous = (step.control_source, step.trigger)
        count += 1
    for event in events:
        rec.set_time("step", sequence=event.episode_step)
        rec.set_time("wall_time", timestamp=event.wall_time_ns * 1e-9)
        rec.log("events", rr.TextLog(f"{event.kind} {event.payload}", level="INFO"))
    return count


def export_rerun(recording: str | os.PathLike[str], rrd_path: str | os.PathLike[str]) -> Path:
    """Write the episode in ``recording`` (a finished ``.mcap``) to ``rrd_path``."""
    rr = _rerun()
    recording, rrd_path = Path(recording), Path(rrd_path)
    if rrd_path.suffix != ".rrd":
        raise ExportError(f"a rerun recording must end in .rrd, got {rrd_path}")
    rrd_path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.save(rrd_path)
    try:
        _log_episode(rec, recording)
    finally:
        rec.flush()
        rec.disconnect()
    return rrd_path


def spawn_viewer(recording: str | os.PathLike[str]) -> None:
    """Open a rerun viewer (the ``rerun`` binary of rerun-sdk) and stream the episode to it."""
    rr = _rerun()
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.spawn()
    try:
        _log_episode(rec, Path(recording))
    finally:
        rec.flush()
