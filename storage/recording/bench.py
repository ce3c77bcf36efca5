"""Recorder throughput: ``python -m storage.recording.bench --sessions 1 8``.

Each session is its own process (as in the server: one worker process per live session) that
records a synthetic episode with a 512-point cloud and an env state every step, as fast as the
recorder accepts without dropping (it waits while the queue is full, so the figure is the
writer's sustained rate, not the queue's). Reports steps/s per session and in total, and bytes
per step of the finished files.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from protocol.vocabulary import EpisodeOutcome
from storage.recording.recorder import EpisodeRecorder
from storage.recording.synthetic import SYNTHETIC_POINTS, synthetic_meta, synthetic_step


def _session(args: tuple[str, int, int, float]) -> dict[str, float]:
    directory, index, steps, start_at = args
    rng = np.random.default_rng(index)
    pool = [synthetic_step(i, rng) for i in range(64)]
    recorder = EpisodeRecorder(Path(directory) / f"session-{index}.mcap",
                               synthetic_meta(f"bench-{index}"))
    time.sleep(max(0.0, start_at - time.time()))
    began = time.perf_counter()
    write_s = np.empty(steps)
    for i in range(steps):
        step = dataclasses.replace(pool[i % len(pool)], episode_step=i,
                                   wall_time_ns=time.time_ns())
        while recorder.pending_steps >= recorder.max_pending:
            time.sleep(0.0005)
        called = time.perf_counter()
        recorder.write(step)
        write_s[i] = time.perf_counter() - called
    summary = recorder.close(EpisodeOutcome.SUCCEEDED)
    elapsed = time.perf_counter() - began
    return {"steps": summary.steps_written, "dropped": summary.steps_dropped,
            "elapsed_s": elapsed, "bytes": summary.bytes_written,
            "write_us_p50": float(np.percentile(write_s, 50) * 1e6),
            "write_us_p99": float(np.percentile(write_s, 99) * 1e6)}


def measure(sessions: int, steps: int) -> dict[str, float]:
    """Run ``sessions`` recording processes at once; aggregate their throughput."""
    with tempfile.TemporaryDirectory(prefix="tandem-bench-") as directory:
        start_at = time.time() + 1.0 + 0.2 * sessions  # all processes start writing together
        context = multiprocessing.get_context("spawn")
        with context.Pool(sessions) as pool:
            results = pool.map(_session, [(directory, i, steps, start_at)
                                          for i in range(sessions)])
    total_steps = sum(r["steps"] for r in results)
    wall = max(r["elapsed_s"] for r in results)
    return {
        "sessions": sessions,
        "points_per_step": SYNTHETIC_POINTS,
        "steps_per_session": steps,
        "dropped": sum(r["dropped"] for r in results),
        "steps_per_s_total": total_steps / wall,
        "steps_per_s_per_session_min": min(r["steps"] / r["elapsed_s"] for r in results),
        "bytes_per_step": sum(r["bytes"] for r in results) / total_steps,
        # Time the control loop spends in write() (queueing only; never disk).
        "write_us_p50": statistics.median(r["write_us_p50"] for r in results),
        "write_us_p99_max": max(r["write_us_p99"] for r in results),
        "cpu_count": os.cpu_count() or 0,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m storage.recording.bench",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, nargs="+", default=[1, 8])
    parser.add_argument("--steps", type=int, default=2000, help="steps per session")
    args = parser.parse_args(argv)
    for sessions in args.sessions:
        print(json.dumps(measure(sessions, args.steps)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
