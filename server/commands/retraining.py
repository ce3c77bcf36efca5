"""`tandem retraining schedule|request|jobs|show|cancel`: scheduled retraining, by command.

The same database rows as ``/api/v1/retraining`` (the server's ``TANDEM_*`` settings or
``--database-url``); a running server's scheduler claims and runs what is queued here, and stops
a running job whose cancel is requested here. ``schedule --task T --corrective-episodes K
--cron "0 3 * * *"`` sets when T retrains by itself (``--disable`` keeps it, switched off);
``request --task T`` queues a job now; ``jobs`` lists them, newest first; ``show ID`` prints one
with its progress, log tail and outcome; ``cancel ID`` cancels it. ``worker`` runs the scheduler
alone in the foreground, claiming and running jobs on this host (a GPU trainer; servers then set
``TANDEM_RETRAIN__RUN_JOBS=false``), until SIGINT or SIGTERM.
"""

from __future__ import annotations

import argparse
import getpass
import json
import sys
from collections.abc import Callable
from typing import Any


def _job(row: Any) -> dict[str, Any]:
    def text(value: object) -> str | None:
        return None if value is None else str(value)

    return {"id": str(row.id), "task": row.task, "trigger": str(row.trigger),
            "status": str(row.status), "requested_by": row.requested_by,
            "claimed_by": row.claimed_by, "progress": {"done": row.progress_done,
                                                      "total": row.progress_total,
                                                      "text": row.progress_text},
            "dataset_id": text(row.dataset_id), "policy_version_id": text(row.policy_version_id),
            "promoted": row.promoted, "error": row.error, "result": row.result,
            "log_tail": row.log_tail, "created_at": row.created_at.isoformat(),
            "ended_at": row.ended_at.isoformat() if row.ended_at else None}


def _run(args: argparse.Namespace, work: Callable[[Any], Any]) -> int:
    from server.policies.storage_access import open_server_storage
    from server.retraining.cron import CronError
    from storage.errors import StorageError

    try:
        database, _ = open_server_storage(args.database_url)
        try:
            out = work(database)
        finally:
            database.close()
    except (StorageError, CronError) as exc:
        print(f"tandem retraining {args.retraining_command}: {exc}", file=sys.stderr)
        return 1
    if args.json or not isinstance(out, list):
        print(json.dumps(out, indent=2))
    else:
        for job in out:
            progress = job["progress"]
            print(f"{job['id']}  {job['task']:<11}{job['status']:<10}{job['trigger']:<20}"
                  f"{progress['done']}/{progress['total']} {progress['text'] or ''}"
                  f"{'  ' + job['error'] if job['error'] else ''}")
    return 0


def _schedule(args: argparse.Namespace) -> int:
    from server.retraining.cron import CronExpression
    from storage.db.retrain_jobs import set_schedule

    def work(database: Any) -> dict[str, Any]:
        cron = CronExpression.parse(args.cron).text if args.cron else None
        config = {"retrain_args": args.retrain_arg or []}
        if args.gate_margin is not None:
            config["gate_margin"] = args.gate_margin
        with database.transaction() as tx:
            row = set_schedule(tx, args.task, enabled=not args.disable,
                               corrective_episodes=args.corrective_episodes, cron=cron,
                               config=config)
            return {"task": row.task, "enabled": row.enabled,
                    "corrective_episodes": row.corrective_episodes, "cron": row.cron,
                    "config": row.config}

    return _run(args, work)


def _request(args: argparse.Namespace) -> int:
    from server.retraining.scheduler import request_job

    return _run(args, lambda database: _job(request_job(
        database, args.task, requested_by=f"cli:{getpass.getuser()}")))


def _jobs(args: argparse.Namespace) -> int:
    from storage.db.retrain_jobs import list_jobs

    def work(database: Any) -> list[dict[str, Any]]:
        with database.read() as tx:
            return [_job(r) for r in list_jobs(tx, task=args.task, limit=args.limit)]

    return _run(args, work)


def _show(args: argparse.Namespace) -> int:
    from storage.db.retrain_jobs import get_job

    def work(database: Any) -> dict[str, Any]:
        with database.read() as tx:
            return _job(get_job(tx, args.job_id))

    return _run(args, work)


def _cancel(args: argparse.Namespace) -> int:
    from storage.db.retrain_jobs import request_cancel

    def work(database: Any) -> dict[str, Any]:
        with database.transaction() as tx:
            return _job(request_cancel(tx, args.job_id))

    return _run(args, work)


def _worker(args: argparse.Namespace) -> int:
    """The scheduler alone, in the foreground: a trainer host's claim on queued jobs."""
    import signal

    from server.retraining.scheduler import RetrainScheduler
    from server.settings import TandemSettings
    from storage.db import Database, upgrade_database

    settings = TandemSettings()
    settings.retrain.run_jobs = True
    if args.database_url:
        settings.database_url = args.database_url
    assert settings.database_url is not None
    upgrade_database(settings.database_url)
    database = Database.open(settings.database_url)
    scheduler = RetrainScheduler(settings, database)
    for sig in (signal.SIGTERM, signal.SIGINT):  # the loop ends; stop() below cleans up
        signal.signal(sig, lambda *_: scheduler.request_stop())
    print(f"tandem retraining worker {scheduler.claimant}: claiming jobs every "
          f"{settings.retrain.poll_s:g} s", file=sys.stderr, flush=True)
    try:
        scheduler.run_forever()
    finally:
        scheduler.stop()
        database.close()
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("retraining", help="scheduled retraining: schedule, request, "
                                                      "jobs, show, cancel")
    which = parser.add_subparsers(dest="retraining_command", metavar="SUBCOMMAND",
                                  required=True)

    def common(sub: argparse.ArgumentParser) -> None:
        sub.add_argument("--database-url", help="default: the server's database")
        sub.add_argument("--json", action="store_true", help="print JSON")

    schedule = which.add_parser("schedule", help="when a task retrains by itself")
    schedule.add_argument("--task", required=True)
    schedule.add_argument("--corrective-episodes", type=int, metavar="K",
                          help="once K corrective episodes finished since the last job")
    schedule.add_argument("--cron", help="a 5-field cron expression, UTC")
    schedule.add_argument("--retrain-arg", action="append", metavar="ARG",
                          help="an argument for tandem retrain (repeat)")
    schedule.add_argument("--gate-margin", type=float, help="default: the server's")
    schedule.add_argument("--disable", action="store_true", help="keep it, switched off")
    common(schedule)
    schedule.set_defaults(func=_schedule)
    request = which.add_parser("request", help="queue a job now")
    request.add_argument("--task", required=True)
    common(request)
    request.set_defaults(func=_request)
    jobs = which.add_parser("jobs", help="jobs, newest first")
    jobs.add_argument("--task")
    jobs.add_argument("--limit", type=int, default=20)
    common(jobs)
    jobs.set_defaults(func=_jobs)
    worker = which.add_parser("worker", help="claim and run queued jobs here, in the "
                                             "foreground (a trainer host)")
    worker.add_argument("--database-url", help="default: the server's database")
    worker.set_defaults(func=_worker)
    for name, func, text in (("show", _show, "one job: progress, log tail, outcome"),
                             ("cancel", _cancel, "cancel a queued or running job")):
        sub = which.add_parser(name, help=text)
        sub.add_argument("job_id")
        common(sub)
        sub.set_defaults(func=func)
