"""`run_dagger`: rounds of autonomy with the simulated corrector, each followed by retraining
through the real scheduler, starting from the current (shipped) task policy.

One real `tandem serve` (its own data directory, scheduler on) holds everything. Per round:

1. **Collect**: autonomy sessions on this round's collection seeds, the corrector watching
   (`server.evaluation.autonomy` with its ``off`` arm disabled): the policy drives, the
   corrector takes over when a detector hands over or on its own judgement, corrects and hands
   back. Recorded like any session: these are the corrections the next policy learns from.
2. **Freeze** the task's dataset version (`storage.dataset_versions`): every successful
   episode and every corrective segment collected so far (DAgger aggregates); the job below
   freezes the same data and finds this version by its content hash.
3. **Comparison arm** (when compared): `tandem retrain` with another weighting (uniform by
   default) on that version, fine-tuned from the same starting policy; registered, never
   promoted.
4. **Retrain through the scheduler**: a job requested over REST (``POST
   /api/v1/retraining/jobs``) runs in its own process: freeze, `tandem retrain` with the
   round's weighting (IWR by default), the gate on the gate seeds, promote or refuse.
5. **Evaluate** with interventions off, on the report seeds, in this process (the protocol of
   `tandem eval policy`: one episode per seed, 600 steps): the promoted policy, the job's
   candidate when it was refused, and the comparison arm's.

Seeds: collection seeds (one block per round), gate seeds (the server's) and report seeds are
disjoint; a job whose dataset held a gate seed would be refused. The corrector was tuned on
seeds 21000-21049 only.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import httpx

from server.evaluation.autonomy import AutonomyEvalConfig, arm_cell, run_autonomy_eval
from server.evaluation.autonomy_summary import steps_by_source, summarise_autonomy
from server.evaluation.errors import EvaluationError
from server.evaluation.records import EpisodeRecord
from server.evaluation.stats import wilson_interval

Progress = Callable[[str], None]
FINAL_JOB_STATUSES = ("succeeded", "failed", "cancelled")
HUMAN = "human:correction"


@dataclass(frozen=True)
class DaggerConfig:
    out_dir: Path
    task: str = "pick_place"
    robot: str = "xarm7_ability"
    rounds: int = 3
    episodes_per_round: int = 20
    first_collect_seed: int = 24000
    """Round r collects on seeds first + (r-1) * episodes_per_round onwards."""
    report_seeds: tuple[int, ...] = tuple(range(22000, 22050))
    corrector: str = "expert"
    weighting: str = "iwr"
    compare: str | None = "uniform"
    """The comparison arm's weighting (None: no arm); never the run's own `weighting`."""
    retrain_args: tuple[str, ...] = ()
    """More `tandem retrain` options for every round (e.g. ``--epochs 20``)."""
    gate_seeds: tuple[int, ...] | None = None
    """None: the server's (`RetrainSettings.gate_seeds`)."""
    concurrency: int = 1
    block: int = 5
    max_steps: int = 600
    grasp_handoff: bool = True
    """The task policy hands its grasps to the grasp policy in the collection sessions, in the
    gate (`RetrainSettings.gate_grasp_handoff`) and in the report scores, as sessions run it
    by default; False: it grasps itself in all three."""
    job_timeout_s: float = 3600.0
    initial_data: Path | None = None
    """A Tandem data directory holding the demonstrations the starting policy learned from
    (its index, recordings, secret and admin key): the server starts on a copy of it, so every
    round's dataset aggregates them with the corrections (DAgger's D0 + D1 + ...). None: the
    corrections alone."""

    def __post_init__(self) -> None:
        if self.compare is not None and self.compare == self.weighting:
            raise EvaluationError(f"the comparison arm's weighting ({self.compare}) is the "
                                  "run's own: compare another, or none")

    def collect_seeds(self, round_number: int) -> tuple[int, ...]:
        first = self.first_collect_seed + (round_number - 1) * self.episodes_per_round
        return tuple(range(first, first + self.episodes_per_round))


@dataclass
class PolicyScore:
    label: str
    successes: int
    episodes: int
    per_seed: list[dict[str, Any]] = field(default_factory=list)
    """``seed``, ``object_id``, ``success`` per evaluation seed (empty in a ``dagger.json``
    written before they were kept)."""

    def as_dict(self) -> dict[str, Any]:
        return {"label": self.label, "successes": self.successes, "episodes": self.episodes,
                "success": wilson_interval(self.successes, self.episodes).as_dict(),
                "per_seed": self.per_seed}

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> PolicyScore | None:
        if data is None:
            return None
        return cls(str(data["label"]), int(data["successes"]), int(data["episodes"]),
                   list(data.get("per_seed") or []))


@dataclass
class RoundResult:
    round: int
    collected: dict[str, Any] = field(default_factory=dict)
    dataset: dict[str, Any] = field(default_factory=dict)
    job: dict[str, Any] = field(default_factory=dict)
    promoted: PolicyScore | None = None
    candidate: PolicyScore | None = None
    arm: PolicyScore | None = None
    """The comparison arm: the same dataset version retrained with `arm_weighting`."""
    weighting: str | None = None
    """The job's weighting (None: round 0, or a run written before it was kept)."""
    arm_weighting: str | None = None

    def as_dict(self) -> dict[str, Any]:
        return {"round": self.round, "collected": self.collected, "dataset": self.dataset,
                "job": self.job, "weighting": self.weighting,
                "arm_weighting": self.arm_weighting,
                **{name: None if score is None else score.as_dict()
                   for name, score in (("promoted", self.promoted),
                                       ("candidate", self.candidate),
                                       ("arm", self.arm))}}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RoundResult:
        """A round as `as_dict` wrote it (``dagger.json``). A run written when the arm was
        always uniform keeps it under ``uniform``."""
        legacy = data.get("uniform")
        arm = data.get("arm", legacy)
        return cls(int(data["round"]), dict(data.get("collected") or {}),
                   dict(data.get("dataset") or {}), dict(data.get("job") or {}),
                   PolicyScore.from_dict(data.get("promoted")),
                   PolicyScore.from_dict(data.get("candidate")),
                   PolicyScore.from_dict(arm), data.get("weighting"),
                   data.get("arm_weighting") or ("uniform" if legacy is not None else None))


def read_rounds(out_dir: Path) -> list[RoundResult]:
    """The rounds a run wrote to ``out_dir/dagger.json``."""
    path = out_dir / "dagger.json"
    try:
        rows = json.loads(path.read_text())
    except FileNotFoundError:
        raise EvaluationError(f"no {path}: run `tandem eval dagger --out {out_dir}` first") \
            from None
    except json.JSONDecodeError as exc:
        raise EvaluationError(f"{path} is not JSON: {exc}") from None
    return [RoundResult.from_dict(row) for row in rows]


def score_checkpoint(path: Path, label: str, config: DaggerConfig, progress: Progress
                     ) -> PolicyScore:
    """Autonomous success with interventions off on the report seeds (in this process,
    `tandem eval policy`'s protocol; with the shipped grasp policy taking the grasps if
    `config.grasp_handoff`, as the run's sessions and gate have it)."""
    from policies.task.evaluation import evaluate_policy
    from policies.task.grasp_handoff import load_grasp_handoff
    from policies.task.policy import TaskPolicy

    policy = TaskPolicy.load(path)
    handoff = load_grasp_handoff(None, config.robot) if config.grasp_handoff else None
    rollouts = evaluate_policy(policy, config.report_seeds, max_steps=config.max_steps,
                               handoff=handoff)
    score = PolicyScore(label, sum(r.success for r in rollouts), len(rollouts),
                        [{"seed": r.seed, "object_id": r.object_id, "success": r.success}
                         for r in rollouts])
    progress(f"  {label}: {score.successes}/{score.episodes} autonomous on the report seeds")
    return score


def collection_summary(records: Sequence[EpisodeRecord], corrector: str) -> dict[str, Any]:
    """Success, interventions, human-step share and operator time per episode of a round (the
    operator's steps at each episode's own step length, sim time over steps)."""
    (summary,) = summarise_autonomy(records, [corrector], "controller")
    seconds = [steps_by_source(r).get(HUMAN, 0) * (r.sim_time_s or 0.0) / r.steps
               for r in records if r.steps]
    return {**summary.as_dict(),
            "operator_s_per_episode": sum(seconds) / len(seconds) if seconds else None}


class Dagger:
    """The demonstration's state: its server, storage and figures (`run_dagger`)."""

    def __init__(self, config: DaggerConfig, server_url: str, api_key: str, data_dir: Path,
                 progress: Progress) -> None:
        self.config = config
        self.server_url, self.api_key, self.data_dir = server_url, api_key, data_dir
        self.progress = progress
        self.cache = config.out_dir / "checkpoints"
        self.database_url = f"sqlite:///{data_dir / 'tandem.db'}"

    # ----------------------------------------------------------------- storage
    def _storage(self) -> tuple[Any, Any]:
        from server.policies.storage_access import open_server_storage

        return open_server_storage(self.database_url, str(self.data_dir))

    def current(self) -> tuple[Path, str]:
        from server.policies.current import current_task_checkpoint

        database, store = self._storage()
        try:
            found = current_task_checkpoint(database, store, self.config.task, self.cache)
        finally:
            database.close()
        return found.path, found.label

    def version_checkpoint(self, version_id: str) -> tuple[Path, str]:
        from storage.db import get_policy_version

        database, store = self._storage()
        try:
            with database.read() as tx:
                row = get_policy_version(tx, version_id)
                key, label, kind, number = row.checkpoint_key, row.label, row.kind, row.version
            path = store.get_file(key, self.cache / f"{kind}-{number}.pt")
        finally:
            database.close()
        return path, label

    def versions_ran(self, since: datetime) -> dict[str, int]:
        """Task-policy labels the episodes started since `since` ran, by count (the indexed
        ``episode_start`` events name them): a new round's sessions run the promoted one."""
        from sqlalchemy import select

        from storage.db.models import EventRow

        database, _ = self._storage()
        try:
            with database.read() as tx:
                payloads = list(tx.scalars(select(EventRow.payload).where(
                    EventRow.kind == "episode_start", EventRow.occurred_at >= since)))
        finally:
            database.close()
        counts: dict[str, int] = {}
        for payload in payloads:
            label = str((payload or {}).get("policy_version") or "?")
            counts[label] = counts.get(label, 0) + 1
        return counts

    def freeze(self) -> dict[str, Any]:
        from storage.dataset_versions import DatasetSpec, freeze_dataset

        database, store = self._storage()
        try:
            frozen = freeze_dataset(database, store,
                                    DatasetSpec(task=self.config.task, robot=self.config.robot))
            dataset = frozen.dataset
            return {"id": str(dataset.id), "name": dataset.name,
                    "content_hash": dataset.content_hash, "episodes": dataset.episode_count,
                    "steps": dataset.step_count, "steps_by_source": dataset.steps_by_source}
        finally:
            database.close()

    # ----------------------------------------------------------------- training
    def retrain_arm(self, dataset_id: str, weighting: str) -> tuple[Path, str]:
        """The comparison arm: `tandem retrain --weighting <weighting>` on the round's version,
        registered and never promoted (no gate runs for it)."""
        command = [sys.executable, "-m", "server.cli", "retrain", "--task", self.config.task,
                   "--dataset", dataset_id, "--weighting", weighting,
                   "--database-url", self.database_url, "--object-store-url", str(self.data_dir),
                   *self.config.retrain_args]
        self.progress(f"  {weighting} arm: tandem retrain --weighting {weighting}")
        done = subprocess.run(command, capture_output=True, text=True, env={**os.environ})
        if done.returncode != 0:
            raise EvaluationError(f"the {weighting} arm's retrain failed (exit "
                                  f"{done.returncode}): {done.stderr.strip()[-1500:]}")
        answer = json.loads(done.stdout.strip().splitlines()[-1])
        return self.version_checkpoint(str(answer["policy_version_id"]))

    def request_job(self) -> dict[str, Any]:
        config: dict[str, Any] = {"retrain_args": ["--weighting", self.config.weighting,
                                                   *self.config.retrain_args]}
        if self.config.gate_seeds is not None:
            config["gate_seeds"] = list(self.config.gate_seeds)
        headers = {"Authorization": f"Bearer {self.api_key}"}
        with httpx.Client(base_url=self.server_url, headers=headers, timeout=60,
                          trust_env=False) as client:
            created = client.post("/api/v1/retraining/jobs",
                                  json={"task": self.config.task, "config": config})
            if created.status_code != 201:
                raise EvaluationError(f"requesting the retraining job: HTTP "
                                      f"{created.status_code} {created.text}")
            job = created.json()
            deadline = time.monotonic() + self.config.job_timeout_s
            shown = ""
            while job["status"] not in FINAL_JOB_STATUSES:
                if time.monotonic() > deadline:
                    raise EvaluationError(f"job {job['id']} still {job['status']} after "
                                          f"{self.config.job_timeout_s:.0f} s")
                time.sleep(2.0)
                job = client.get(f"/api/v1/retraining/jobs/{job['id']}").json()
                text = (job.get("progress") or {}).get("text") or ""
                if text and text != shown:
                    self.progress(f"  job {job['status']}: {text}")
                    shown = text
        return job


def copy_initial_data(source: Path, data_dir: Path, progress: Progress) -> None:
    """Start the demonstration's server on a copy of `source` (never on it: the rounds add
    episodes, policy versions and datasets)."""
    import shutil
    import sqlite3

    database = source / "tandem.db"
    if not database.is_file() or not (source / "recordings").is_dir():
        raise EvaluationError(f"{source} is not a Tandem data directory (no tandem.db and "
                              "recordings/)")
    if data_dir.exists():
        raise EvaluationError(f"{data_dir} exists: give --out a new directory")
    data_dir.mkdir(parents=True)
    with sqlite3.connect(database) as original, \
            sqlite3.connect(data_dir / "tandem.db") as copy:
        original.backup(copy)
    shutil.copytree(source / "recordings", data_dir / "recordings")
    for name in ("secret", "admin.key"):  # the index's keys are keyed with its secret
        if (source / name).is_file():
            shutil.copy2(source / name, data_dir / name)
    progress(f"initial data: a copy of {source}")


def run_dagger(config: DaggerConfig, progress: Progress = print) -> list[RoundResult]:
    """Round 0 (the starting policy) and every round; the figures are also written to
    ``out_dir/dagger.json`` after each round, so an interrupted run keeps what it measured."""
    from server.launcher import ServerProcess

    config.out_dir.mkdir(parents=True, exist_ok=True)
    data_dir = config.out_dir / "server"
    if config.initial_data is not None:
        copy_initial_data(config.initial_data, data_dir, progress)
    env = {"TANDEM_RETRAIN__SCHEDULER": "true", "TANDEM_RETRAIN__POLL_S": "2",
           "TANDEM_EPISODE_TIME_LIMIT_S": "30", "TANDEM_MAX_LIVE_SESSIONS": "8",
           "TANDEM_RETRAIN__GATE_GRASP_HANDOFF": str(config.grasp_handoff).lower()}
    results: list[RoundResult] = []
    with ServerProcess(data_dir, env).running() as server:
        if server.api_key is None:
            raise EvaluationError(f"no admin key in {data_dir}: give --out a new directory "
                                  "(and --initial-data a directory with its admin.key)")
        dagger = Dagger(config, server.base_url, server.api_key, data_dir, progress)
        path, label = dagger.current()
        progress(f"round 0: {label}")
        start = RoundResult(0, promoted=score_checkpoint(path, label, config, progress))
        results.append(start)
        _write(config.out_dir, results)
        for number in range(1, config.rounds + 1):
            results.append(_round(dagger, number, server.base_url, server.api_key, data_dir))
            _write(config.out_dir, results)
    return results


def _round(dagger: Dagger, number: int, server_url: str, api_key: str, data_dir: Path
           ) -> RoundResult:
    config, progress = dagger.config, dagger.progress
    result = RoundResult(number)
    seeds = config.collect_seeds(number)
    progress(f"round {number}: collecting on seeds {seeds[0]}-{seeds[-1]} with the "
             f"{config.corrector} corrector")
    collect = AutonomyEvalConfig(
        seeds=seeds, task=config.task, correctors=(config.corrector,), off=False,
        grasp_handoff=config.grasp_handoff, concurrency=config.concurrency, block=config.block,
        results_path=config.out_dir / f"round_{number}.jsonl", server=server_url,
        api_key=api_key, data_dir=data_dir)
    started = datetime.now(UTC)
    run = run_autonomy_eval(collect, progress)
    if run.run_errors:
        raise EvaluationError(f"round {number}: {len(run.run_errors)} sessions failed: "
                              f"{run.run_errors[:2]}")
    records = [r for r in run.records if r.cell == arm_cell(config.corrector, "controller").name]
    result.collected = collection_summary(records, config.corrector)
    result.collected["policy_versions_ran"] = dagger.versions_ran(started)
    result.dataset = dagger.freeze()
    progress(f"  dataset {result.dataset['name']} ({result.dataset['content_hash'][:12]}): "
             f"{result.dataset['episodes']} episodes, {result.dataset['steps']} steps")
    result.weighting = config.weighting
    if config.compare is not None:
        path, label = dagger.retrain_arm(result.dataset["id"], config.compare)
        result.arm = score_checkpoint(path, f"{label} ({config.compare})", config, progress)
        result.arm_weighting = config.compare
    job = dagger.request_job()
    result.job = {key: job.get(key) for key in ("id", "status", "promoted", "error",
                                                "policy_version_id", "dataset_id")}
    result.job["gate"] = (job.get("result") or {}).get("gate")
    if job["status"] != "succeeded":
        raise EvaluationError(f"round {number}: retraining job {job['id']} {job['status']}: "
                              f"{job.get('error')}")
    path, label = dagger.current()
    result.promoted = score_checkpoint(path, label, config, progress)
    if not job.get("promoted") and job.get("policy_version_id"):
        refused, refused_label = dagger.version_checkpoint(str(job["policy_version_id"]))
        result.candidate = score_checkpoint(refused, f"{refused_label} (refused)", config,
                                            progress)
    return result


def _write(out_dir: Path, results: Sequence[RoundResult]) -> None:
    (out_dir / "dagger.json").write_text(json.dumps([r.as_dict() for r in results], indent=1))


def _pct(score: PolicyScore | None) -> str:
    if score is None:
        return "–"
    interval = wilson_interval(score.successes, score.episodes)
    return (f"{score.successes}/{score.episodes} = {100 * (interval.estimate or 0):.0f} % "
            f"[{100 * (interval.low or 0):.0f}, {100 * (interval.high or 0):.0f}]")


def _arm(result: RoundResult) -> str:
    if result.arm is None:
        return "–"
    return f"{result.arm_weighting or '?'}: {_pct(result.arm)}"


def _gate(job: dict[str, Any]) -> str:
    gate = job.get("gate") or {}
    if not gate:
        return "–"
    new, old = gate["candidate"], gate["incumbent"]
    verdict = "promoted" if job.get("promoted") else "refused"
    return (f"{new['label']} {new['successes']}/{new['episodes']} vs {old['label']} "
            f"{old['successes']}/{old['episodes']}: {verdict}")


def _collected(collected: dict[str, Any]) -> str:
    if not collected:
        return "–"
    share = collected.get("human_step_share")
    interventions = (collected.get("interventions_per_episode") or {}).get("estimate")
    operator_s = collected.get("operator_s_per_episode")
    return " / ".join([
        f"{collected.get('successes')}/{collected.get('episodes')}",
        "–" if share is None else f"{100 * share:.1f} %",
        "–" if interventions is None else f"{interventions:.2f}",
        "–" if operator_s is None else f"{operator_s:.1f} s"])


def dagger_table(results: Sequence[RoundResult]) -> str:
    """The per-round table (markdown): the policy each round ends with and its autonomous
    success, the job's candidate when the gate refused it, the comparison arm, the gate's paired
    figures, the collection (corrector success, human-step share, interventions and operator
    seconds per episode) and the dataset version."""
    lines = ["| round | policy the round ends with | **autonomous success** [Wilson 95 %] | "
             "refused candidate | comparison arm | gate (paired, gate seeds) | collection: "
             "success / human-step share / interventions per episode / operator time per "
             "episode | dataset (episodes, hash) |",
             "|---:|---|---:|---:|---:|---|---|---|"]
    for r in results:
        digest = r.dataset.get("content_hash")
        dataset = f"{r.dataset.get('episodes')}, `{digest[:12]}`" if digest else "–"
        lines.append(
            f"| {r.round} | {r.promoted.label if r.promoted else '–'} | "
            f"**{_pct(r.promoted)}** | {_pct(r.candidate)} | {_arm(r)} | "
            f"{_gate(r.job)} | {_collected(r.collected)} | {dataset} |")
    return "\n".join(lines)


def plot_rounds(results: Sequence[RoundResult], path: Path) -> Path:
    """Success per round with its 95 % intervals (the promoted policy, the comparison arm),
    as a PNG; each line named by its weighting where the run kept it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(5.5, 3.6), dpi=120)
    weighting = next((r.weighting for r in results if r.weighting), None)
    arm = next((r.arm_weighting for r in results if r.arm_weighting), "comparison")
    for name, pick, marker in ((f"promoted ({weighting})" if weighting else "promoted",
                                lambda r: r.promoted, "o"),
                               (f"{arm} arm", lambda r: r.arm, "s")):
        points = [(r.round, pick(r)) for r in results if pick(r) is not None]
        if not points:
            continue
        xs = [x for x, _ in points]
        intervals = [wilson_interval(s.successes, s.episodes) for _, s in points]
        ys = [100 * (i.estimate or 0) for i in intervals]
        low = [y - 100 * (i.low or 0) for y, i in zip(ys, intervals, strict=True)]
        high = [100 * (i.high or 0) - y for y, i in zip(ys, intervals, strict=True)]
        axes.errorbar(xs, ys, yerr=[low, high], marker=marker, capsize=4, label=name)
    axes.set_xlabel("DAgger round")
    axes.set_ylabel("autonomous success, %")
    axes.set_ylim(0, 100)
    axes.set_xticks([r.round for r in results])
    axes.grid(alpha=0.3)
    axes.legend(loc="lower right")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    plt.close(figure)
    return path
