"""The summary of a simulated-operator run: what the CLI prints and tests assert on."""

from __future__ import annotations

import statistics
from dataclasses import asdict, dataclass, field
from typing import Any

from clients.session.stats import ClientStats
from clients.sim_operator.episode import EpisodeResult


def _mean(values: list[float]) -> float | None:
    return statistics.fmean(values) if values else None


def _median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def _assist_counts(episode: EpisodeResult) -> dict[str, Any]:
    plan = episode.plan
    return {"grasp_requests": plan.grasp_requests, "policy_grasps": plan.policy_grasps,
            "switcher_handovers": plan.switcher_handovers, "policy_lifts": plan.policy_lifts,
            "policy_failures": list(plan.policy_failures), "self_grasps": plan.self_grasps}


@dataclass
class RunSummary:
    server: str
    session_id: str | None
    task: str
    robot: str | None
    mode: str
    device: str
    skill: str
    codec: str
    episodes_requested: int
    episodes: list[EpisodeResult] = field(default_factory=list)
    run_error: str | None = None
    """Why the run stopped early (connection, protocol or server error); None if it completed."""
    stats: ClientStats | None = None

    @property
    def ok(self) -> bool:
        """Every requested episode *ran* (whatever the task outcome)."""
        return self.run_error is None and len(self.episodes) == self.episodes_requested

    @property
    def successes(self) -> int:
        return sum(1 for e in self.episodes if e.success)

    def as_dict(self) -> dict[str, Any]:
        done = self.episodes
        succeeded = [e for e in done if e.success]
        steps = [float(e.steps) for e in done if e.steps is not None]
        stats = self.stats
        return {
            "ok": self.ok,
            "run_error": self.run_error,
            "server": self.server,
            "session_id": self.session_id,
            "task": self.task,
            "robot": self.robot,
            "mode": self.mode,
            "device": self.device,
            "skill": self.skill,
            "codec": self.codec,
            "episodes_requested": self.episodes_requested,
            "episodes_run": len(done),
            "successes": len(succeeded),
            "success_rate": len(succeeded) / len(done) if done else None,
            "time_to_success_s": {
                "mean": _mean([e.wall_s for e in succeeded]),
                "median": _median([e.wall_s for e in succeeded]),
            },
            "episode_length_steps": {"mean": _mean(steps), "median": _median(steps)},
            "episode_wall_s": {"mean": _mean([e.wall_s for e in done])},
            "grasp_attempts": sum(e.plan.grasp_attempts for e in done),
            "deliberate_misses": sum(e.plan.gross_misses for e in done),
            "failed_grasps": sum(e.plan.failed_grasps for e in done),
            "latency": None if stats is None else {
                "ping_rtt": stats.ping_rtt.summary().as_dict(),
                "input_to_state_rtt": stats.input_rtt.summary().as_dict(),
                "server_input_to_actuation": stats.server_latency.summary().as_dict(),
            },
            "messages": None if stats is None else {
                "sent": stats.sent, "received": stats.received, "states": stats.states,
                "dropped_while_disconnected": stats.dropped_while_disconnected,
                "server_errors": stats.server_errors, "resumes": stats.resumes,
            },
            "episodes": [
                {**{k: v for k, v in asdict(e).items() if k != "plan"},
                 "success": e.success, "grasp_attempts": e.plan.grasp_attempts,
                 "deliberate_misses": e.plan.gross_misses, "failed_grasps": e.plan.failed_grasps,
                 "assist": _assist_counts(e)}
                for e in done
            ],
        }

    def text(self) -> str:
        d = self.as_dict()
        lines = [
            (f"tandem operator --sim: {d['task']} on {d['robot'] or 'default robot'}, "
            f"{d['device']} ({d['codec']}), {d['skill']}, session {d['session_id']}"),
            f"  episodes run      {d['episodes_run']}/{d['episodes_requested']}"
            + ("" if d["ok"] else f"   RUN ERROR: {d['run_error']}"),
        ]
        if d["success_rate"] is not None:
            lines.append(f"  success rate      {d['success_rate']:.0%} ({d['successes']})")
        tts = d["time_to_success_s"]["mean"]
        if tts is not None:
            lines.append(f"  time to success   {tts:.1f} s mean, "
                         f"{d['time_to_success_s']['median']:.1f} s median")
        length = d["episode_length_steps"]["mean"]
        if length is not None:
            lines.append(f"  episode length    {length:.0f} steps mean")
        lines.append(f"  grasp attempts    {d['grasp_attempts']} "
                     f"({d['deliberate_misses']} deliberate misses, "
                     f"{d['failed_grasps']} seen failing)")
        if d["latency"] is not None:
            for label, key in (("ping RTT", "ping_rtt"), ("input->state RTT", "input_to_state_rtt"),
                               ("server latency", "server_input_to_actuation")):
                p = d["latency"][key]
                if p["count"]:
                    lines.append(f"  {label:<17} p50 {p['p50_ms']:.1f} ms, "
                                 f"p99 {p['p99_ms']:.1f} ms ({p['count']} samples)")
        return "\n".join(lines)
