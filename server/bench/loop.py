"""``tandem bench loop``: the session loop measured end to end, through real sockets.

Two measurements against a real `tandem serve` (a private one on a free port unless ``--server``
names one), with operators that are `clients.session.SessionClient`s streaming controller poses
(clutch held, the arm moving along a circle, the trigger opening and closing the hand):

1. **Latency** — one session, one operator at each ``--rates`` (default 30 and 90 Hz):
   input-to-actuation latency as the server measures it (receive -> the step that applies it
   starts the physics; ``state.timing.latency_ms``), round-trip time as the client measures it
   (send -> the first state echoing that input), p50/p99, and loop overruns.
2. **Capacity** — sessions added one at a time, every one with an operator at 30 Hz, until one of
   them stops being real time: its achieved control rate falls below ``REALTIME_RATE_FRACTION``
   of nominal or its p99 input-to-actuation exceeds one control period + ``LATENCY_SLACK_MS``.

The private server records every step (MCAP with 512-point clouds), like a real deployment.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import secrets
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from server.worker.memory import process_memory

if TYPE_CHECKING:  # for the annotations only; the functions import what they run
    from clients.session import SessionClient, SessionsApi

REALTIME_RATE_FRACTION = 0.97
LATENCY_SLACK_MS = 5.0
WARMUP_S = 2.0


@dataclass
class Window:
    """What one operator saw during one measurement window."""

    rate_hz: float
    seconds: float
    steps: int
    overruns: int
    latency: dict[str, Any]
    round_trip: dict[str, Any]
    control_hz: float
    worker_cpu_ms_per_step: float | None = None
    """CPU time of the session's worker process (all its threads) per control step."""
    server: str = ""
    """Which server ran the session (its base URL), when several share the database."""
    worker_memory_mb: dict[str, float] | None = None
    """The worker's RSS, PSS and USS at the window's end (`server.worker.memory`): USS is what
    one more session adds."""

    @property
    def step_rate_hz(self) -> float:
        return self.steps / self.seconds if self.seconds > 0 else 0.0

    def realtime(self) -> bool:
        period_ms = 1000.0 / self.control_hz
        p99 = self.latency.get("p99_ms")
        return (self.step_rate_hz >= REALTIME_RATE_FRACTION * self.control_hz
                and p99 is not None and p99 <= period_ms + LATENCY_SLACK_MS)

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "step_rate_hz": round(self.step_rate_hz, 2),
                "realtime": self.realtime()}


@dataclass
class LoopReport:
    latency: list[dict[str, Any]] = field(default_factory=list)
    capacity: list[dict[str, Any]] = field(default_factory=list)
    max_realtime_sessions: int = 0
    settings: dict[str, Any] = field(default_factory=dict)


class StreamingOperator:
    """One SessionClient streaming controller samples at a fixed rate until stopped."""

    def __init__(self, client: SessionClient, rate_hz: float, phase: float = 0.0,
                 worker_pid: int | None = None, server: str = "") -> None:
        self.client, self.rate_hz, self.phase = client, rate_hz, phase
        self.worker_pid = worker_pid
        self.server = server
        self._task: asyncio.Task[None] | None = None
        self._stop = asyncio.Event()

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._run())

    async def stop(self) -> None:
        self._stop.set()
        if self._task is not None:
            await self._task

    async def _run(self) -> None:
        period = 1.0 / self.rate_hz
        t0 = time.monotonic()
        k = 0
        while not self._stop.is_set():
            t = k * period
            angle = self.phase + 2 * math.pi * 0.2 * t  # a 5 s circle, 5 cm radius
            position = (0.05 * math.cos(angle) - 0.05, 0.05 * math.sin(angle), 0.0)
            trigger = 0.5 - 0.5 * math.cos(2 * math.pi * 0.1 * t)
            await self.client.send_controller((position, (1.0, 0.0, 0.0, 0.0)),
                                              trigger=trigger, grip=1.0)
            k += 1
            delay = t0 + k * period - time.monotonic()
            if delay > 0:
                await asyncio.sleep(delay)
            else:
                k = math.ceil((time.monotonic() - t0) / period)  # behind: skip, never burst


def _summary(samples: list[float]) -> dict[str, Any]:
    """p50/p99/max in ms of samples in seconds (nearest rank, as `clients.session.stats`)."""
    from clients.session.stats import percentile

    ms = sorted(v * 1000.0 for v in samples)
    if not ms:
        return {"count": 0, "p50_ms": None, "p99_ms": None, "max_ms": None}
    return {"count": len(ms), "p50_ms": round(percentile(ms, 50), 2),
            "p99_ms": round(percentile(ms, 99), 2), "max_ms": round(ms[-1], 2)}


def _process_cpu_s(pid: int | None) -> float | None:
    """User + system CPU seconds of a local process (Linux /proc), None where unreadable."""
    if pid is None:
        return None
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _database_cpu_s() -> dict[int, float]:
    """CPU seconds of each local PostgreSQL process (pid -> seconds): the database the servers
    share, when it runs on this machine."""
    found: dict[int, float] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if (entry / "comm").read_text().strip() != "postgres":
                continue
        except OSError:
            continue
        cpu = _process_cpu_s(int(entry.name))
        if cpu is not None:
            found[int(entry.name)] = cpu
    return found


def _database_activity(database_url: str | None) -> tuple[float, int, int] | None:
    """(monotonic time, committed transactions, rows written) of a PostgreSQL database, from
    its statistics view; None for any other database or when it cannot be read."""
    if not database_url or not database_url.startswith("postgres"):
        return None
    from sqlalchemy import create_engine, text

    engine = create_engine(database_url)
    try:
        with engine.connect() as connection:
            row = connection.execute(text(
                "SELECT xact_commit, tup_inserted + tup_updated + tup_deleted "
                "FROM pg_stat_database WHERE datname = current_database()")).one()
            connection.execute(text("SELECT pg_stat_clear_snapshot()"))
    except Exception:  # noqa: BLE001 - the figure is optional; the benchmark goes on
        return None
    finally:
        engine.dispose()
    return time.monotonic(), int(row[0]), int(row[1])


def _database_rates(sessions: int, before: tuple[float, int, int] | None,
                    after: tuple[float, int, int] | None) -> dict[str, Any]:
    """Transactions and rows written per second per session over a window (the statistics
    collector reports with a delay of up to a second: a long window keeps that small)."""
    if before is None or after is None or after[0] <= before[0] or sessions <= 0:
        return {}
    seconds = after[0] - before[0]
    return {"database_commits_per_s_per_session": round((after[1] - before[1]) / seconds
                                                        / sessions, 2),
            "database_rows_per_s_per_session": round((after[2] - before[2]) / seconds
                                                     / sessions, 2)}


def _database_share(windows: list[Window], cpu0: dict[int, float] | None,
                    cpu1: dict[int, float] | None) -> dict[str, Any]:
    """The database's CPU per session step (processes that lived through the window, plus the
    ones it started: connections come and go), and its share of database + workers."""
    steps = sum(w.steps for w in windows)
    if cpu0 is None or cpu1 is None or not cpu1 or steps <= 0:
        return {}
    used = sum(cpu - cpu0.get(pid, 0.0) for pid, cpu in cpu1.items())
    database_ms = max(used, 0.0) * 1000.0 / steps
    workers_ms = [w.worker_cpu_ms_per_step for w in windows if w.worker_cpu_ms_per_step]
    worker_ms = sum(workers_ms) / len(workers_ms) if workers_ms else None
    share = None if worker_ms is None else database_ms / (database_ms + worker_ms)
    return {"database_cpu_ms_per_step": round(database_ms, 3),
            "database_share": None if share is None else round(share, 4)}


async def _measure(operators: list[StreamingOperator], seconds: float) -> list[Window]:
    starts = []
    for operator in operators:
        stats = operator.client.stats
        state = await operator.client.next_state(timeout=10)
        # The client keeps every sample of the run (bounded far above one window's count):
        # this window's samples are the ones added from here on.
        starts.append((state.step, state.timing.loop_overruns, time.monotonic(),
                       len(stats.server_latency), len(stats.input_rtt),
                       _process_cpu_s(operator.worker_pid)))
    await asyncio.sleep(seconds)
    windows = []
    for operator, (step0, overruns0, t0, lat0, rtt0, cpu0) in zip(operators, starts,
                                                                   strict=True):
        state = await operator.client.next_state(timeout=10)
        elapsed = time.monotonic() - t0
        stats = operator.client.stats
        cpu1 = _process_cpu_s(operator.worker_pid)
        steps = state.step - step0
        cpu_ms = (None if cpu0 is None or cpu1 is None or steps <= 0
                  else round((cpu1 - cpu0) * 1000.0 / steps, 2))
        memory = None if operator.worker_pid is None else process_memory(operator.worker_pid)
        windows.append(Window(
            rate_hz=operator.rate_hz, seconds=round(elapsed, 3), steps=state.step - step0,
            overruns=state.timing.loop_overruns - overruns0,
            latency=_summary(stats.server_latency.values()[lat0:]),
            round_trip=_summary(stats.input_rtt.values()[rtt0:]),
            control_hz=operator.client.welcome.control_hz, worker_cpu_ms_per_step=cpu_ms,
            worker_memory_mb=None if memory is None else asdict(memory),
            server=operator.server,
        ))
    return windows


async def _open_operator(api: SessionsApi, base_url: str, task: str, rate_hz: float, phase: float,
                         binary: bool) -> tuple[str, StreamingOperator]:
    from clients.session import ClientOptions, SessionClient

    created = await api.create_session(task=task)
    detail = await api.start(created["id"])
    client = SessionClient(base_url, created["id"], created["operator_token"],
                           ClientOptions(binary=binary))
    await client.connect()
    await client.send_device("controller", rate_hz=rate_hz)
    operator = StreamingOperator(client, rate_hz, phase, (detail.get("worker") or {}).get("pid"),
                                 server=base_url)
    operator.start()
    return created["id"], operator


async def _close_one(api: SessionsApi, session_id: str, operator: StreamingOperator) -> None:
    await operator.stop()
    await operator.client.close()
    await api.end(session_id)


async def _close(api: SessionsApi, opened: list[tuple[str, StreamingOperator]]) -> None:
    for session_id, operator in opened:
        await _close_one(api, session_id, operator)


async def run_benchmark(base_url: str | list[str], *, task: str, rates: list[float],
                        seconds: float, max_sessions: int, binary: bool,
                        api_key: str | None = None, measure_database: bool = False,
                        database_url: str | None = None) -> LoopReport:
    """Latency on the first server, then capacity with sessions dealt to the servers in turn
    (several `base_url`s: servers sharing one database). `measure_database`: also the CPU of
    this machine's PostgreSQL processes (run nothing else on it then); `database_url` (the
    servers' PostgreSQL): its commits and rows written per session-second."""
    from contextlib import AsyncExitStack

    from clients.session import SessionsApi

    base_urls = [base_url] if isinstance(base_url, str) else list(base_url)
    base_url = base_urls[0]

    report = LoopReport(settings={"task": task, "rates_hz": rates, "window_s": seconds,
                                  "max_sessions": max_sessions, "binary": binary,
                                  "cpu_count": os.cpu_count(),
                                  # The machine may be shared: say how busy it was.
                                  "loadavg_1m_start": round(os.getloadavg()[0], 2)})
    async with AsyncExitStack() as stack:
        apis = [await stack.enter_async_context(SessionsApi(url, timeout_s=300, api_key=api_key))
                for url in base_urls]
        api = apis[0]
        report.settings["servers"] = base_urls
        for rate in rates:
            opened = [await _open_operator(api, base_url, task, rate, 0.0, binary)]
            await asyncio.sleep(WARMUP_S)
            (window,) = await _measure([opened[0][1]], seconds)
            report.latency.append(window.as_dict())
            _print_window(f"latency {rate:g} Hz", window)
            await _close(api, opened)

        dealt: list[tuple[SessionsApi, str, StreamingOperator]] = []
        try:
            for n in range(1, max_sessions + 1):
                which = (n - 1) % len(base_urls)
                session_id, operator = await _open_operator(apis[which], base_urls[which], task,
                                                            30.0, n * 0.7, binary)
                dealt.append((apis[which], session_id, operator))
                await asyncio.sleep(WARMUP_S)
                database_cpu0 = _database_cpu_s() if measure_database else None
                activity0 = await asyncio.to_thread(_database_activity, database_url)
                windows = await _measure([op for _, _, op in dealt], seconds)
                activity1 = await asyncio.to_thread(_database_activity, database_url)
                database_cpu1 = _database_cpu_s() if measure_database else None
                ok = all(w.realtime() for w in windows)
                report.capacity.append({
                    "sessions": n, "realtime": ok, "windows": [w.as_dict() for w in windows],
                    "per_server": {url: sum(1 for w in windows if w.server == url)
                                   for url in base_urls},
                    **_database_share(windows, database_cpu0, database_cpu1),
                    **_database_rates(n, activity0, activity1)})
                worst = min(windows, key=lambda w: w.step_rate_hz)
                _print_window(f"{n} session(s), slowest", worst)
                share = report.capacity[-1].get("database_share")
                if share is not None:
                    row = report.capacity[-1]
                    print(f"{'':>24}  database: {row['database_cpu_ms_per_step']:.3f} ms CPU "
                          f"per session step, {100 * share:.1f} % of database + worker; "
                          f"{row.get('database_commits_per_s_per_session', '?')} commits and "
                          f"{row.get('database_rows_per_s_per_session', '?')} rows written "
                          "per second per session", flush=True)
                if not ok:
                    break
                report.max_realtime_sessions = n
        finally:
            for owner, session_id, operator in dealt:
                await _close_one(owner, session_id, operator)
    report.settings["loadavg_1m_end"] = round(os.getloadavg()[0], 2)
    return report


def _drive(runtime: Any, first: int, count: int) -> None:
    """Tick `runtime` with the benchmark's circle, as fresh samples straight from the server."""
    from protocol import ControllerInput, Pose
    from server.worker.mailbox import MailboxBatch
    from server.worker.messages import OperatorSample

    for i in range(first, first + count):
        angle = 2 * math.pi * 0.2 * i / runtime.control_hz
        message = ControllerInput(
            seq=i + 1, t=0.0, grip=1.0, trigger=0.5 + 0.5 * math.sin(angle),
            pose=Pose(p=[0.05 * math.cos(angle) - 0.05, 0.05 * math.sin(angle), 0.0]))
        runtime.tick(MailboxBatch(OperatorSample(message, time.monotonic())))


def cpu_breakdown(task: str, steps: int = 200) -> list[dict[str, Any]]:
    """CPU per control step of `SessionRuntime.tick` in this process (no sockets): without
    recording, recording without point clouds, and recording with 512-point clouds."""
    import torch

    from protocol import Limits
    from server.worker.build import build_runtime
    from server.worker.mailbox import MailboxBatch
    from server.worker.messages import Command, OperatorPresence, WorkerConfig
    from server.worker.teleop import TeleopMapper
    from sim.workcell import Workcell

    class Discard:
        def send(self, message: Any, coalesce: str | None = None) -> None:
            pass

    torch.set_num_threads(1)  # as in a worker
    workcell = Workcell(task)
    mapper = TeleopMapper(workcell.spec, 1.0 / workcell.control_hz)
    rows = []
    for label, record, points in (("no recording", False, 0), ("recording, no points", True, 0),
                                  ("recording, 512 points", True, 512)):
        with tempfile.TemporaryDirectory(prefix="tandem-cpu-") as directory:
            config = WorkerConfig(session_id="bench", task=task, robot=workcell.robot,
                                  mode="teleop", seed=0, limits=Limits(),
                                  episode_time_limit_s=1e6,
                                  recordings_dir=directory if record else None,
                                  record_points=points)
            runtime = build_runtime(config, workcell, mapper, Discard())
            runtime.tick(MailboxBatch(None, presence=[OperatorPresence(True, connection_id=1)],
                                      commands=[Command("start", 1)]))
            _drive(runtime, 0, 20)  # warm-up
            cpu0 = time.process_time()
            _drive(runtime, 20, steps)
            cpu = (time.process_time() - cpu0) * 1000.0 / steps
            runtime.end_session("bench")
            runtime.join_recordings()
        rows.append({"configuration": label, "cpu_ms_per_step": round(cpu, 2)})
        print(f"{label:>24}: {cpu:6.2f} ms CPU per control step", flush=True)
    workcell.close()
    return rows


def _print_window(label: str, window: Window) -> None:
    lat, rtt = window.latency, window.round_trip
    print(f"{label:>24}: {window.step_rate_hz:5.1f} steps/s of {window.control_hz:g}, "
          f"overruns {window.overruns}, input->actuation p50 {lat['p50_ms'] or 0:.1f} "
          f"p99 {lat['p99_ms'] or 0:.1f} ms, round trip p50 {rtt['p50_ms'] or 0:.1f} "
          f"p99 {rtt['p99_ms'] or 0:.1f} ms, worker CPU {window.worker_cpu_ms_per_step} ms/step, "
          f"{_memory_text(window.worker_memory_mb)}realtime={window.realtime()}", flush=True)


def _memory_text(memory: dict[str, float] | None) -> str:
    if memory is None:
        return ""
    return (f"worker memory USS {memory['uss_mb']:.0f} / PSS {memory['pss_mb']:.0f} / "
            f"RSS {memory['rss_mb']:.0f} MB, ")


def run(args: argparse.Namespace) -> int:
    if args.cpu_breakdown:
        rows = cpu_breakdown(args.task)
        if args.json:
            print(json.dumps(rows, indent=2))
        return 0
    rates = [float(r) for r in args.rates.split(",")]
    if args.servers > 1 and not args.database_url and not args.server:
        print("--servers > 1 needs --database-url (the PostgreSQL they share)", file=sys.stderr)
        return 2
    if args.server:
        report = asyncio.run(run_benchmark(args.server, task=args.task, rates=rates,
                                           seconds=args.seconds,
                                           max_sessions=args.max_sessions, binary=args.binary,
                                           api_key=args.api_key))
    else:
        from contextlib import ExitStack

        from server.launcher import ServerProcess

        with tempfile.TemporaryDirectory(prefix="tandem-bench-") as data, ExitStack() as stack:
            env = {"TANDEM_MAX_LIVE_SESSIONS": str(args.max_sessions + 1),
                   "TANDEM_EPISODE_TIME_LIMIT_S": "3600",
                   "TANDEM_WORKER_START_METHOD": args.start_method,
                   "TANDEM_RETRAIN__SCHEDULER": "false"}
            if args.database_url:
                env["TANDEM_DATABASE_URL"] = args.database_url
                env["TANDEM_OBJECT_STORE_URL"] = (args.object_store_url
                                                  or str(Path(data) / "objects"))
                # Servers sharing a database share the secret the key digests are keyed with.
                env["TANDEM_SECRET"] = os.environ.get("TANDEM_SECRET") or secrets.token_hex(32)
            servers = []
            for index in range(args.servers):
                server = ServerProcess(Path(data) / f"server-{index}", env)
                servers.append(stack.enter_context(server.running()))
            key = servers[0].api_key or os.environ.get("TANDEM_API_KEY")
            if key is None:
                print(f"{args.database_url} has API keys from before, keyed with another "
                      "secret: give the benchmark a new database, or TANDEM_SECRET and "
                      "TANDEM_API_KEY of that one", file=sys.stderr)
                return 2
            print(f"{len(servers)} private server(s): {', '.join(s.base_url for s in servers)}",
                  flush=True)
            report = asyncio.run(run_benchmark(
                [server.base_url for server in servers], task=args.task, rates=rates,
                seconds=args.seconds, max_sessions=args.max_sessions, binary=args.binary,
                api_key=key, measure_database=(args.database_url or "").startswith("postgres"),
                database_url=args.database_url))
    print(f"max concurrent real-time sessions: {report.max_realtime_sessions} (1-min load "
          f"average {report.settings['loadavg_1m_start']} -> {report.settings['loadavg_1m_end']} "
          f"on {report.settings['cpu_count']} cores)")
    if args.json:
        print(json.dumps(asdict(report), indent=2))
    return 0


def register_subcommand(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "loop", help="session loop: input-to-actuation latency, round trip, capacity",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--server", default=None,
                        help="base URL of a running server (default: start a private one)")
    parser.add_argument("--api-key", default=None,
                        help="API key for --server (default: TANDEM_API_KEY)")
    parser.add_argument("--task", default="pick_place")
    parser.add_argument("--rates", default="30,90", help="operator stream rates, Hz")
    parser.add_argument("--seconds", type=float, default=10.0, help="measurement window")
    parser.add_argument("--max-sessions", type=int, default=8)
    parser.add_argument("--binary", action="store_true", help="use the binary encoding")
    parser.add_argument("--servers", type=int, default=1,
                        help="private servers sharing one database (more than one needs "
                        "--database-url: a PostgreSQL they all use); capacity deals the "
                        "sessions to them in turn and reports the database's CPU share")
    parser.add_argument("--database-url", default=None,
                        help="the private servers' database (default: a private SQLite)")
    parser.add_argument("--object-store-url", default=None,
                        help="the private servers' object store (default: a private directory)")
    parser.add_argument("--start-method", choices=("forkserver", "spawn"), default="forkserver",
                        help="how the private server starts session workers (see "
                        "TANDEM_WORKER_START_METHOD)")
    parser.add_argument("--json", action="store_true", help="also print the report as JSON")
    parser.add_argument("--cpu-breakdown", action="store_true",
                        help="instead: CPU per control step in-process, with/without recording")
    parser.set_defaults(func=run)
