"""Measure what ``kill -9`` of a recording process loses: ``python -m storage.recording.killtest``.

Each round starts a real child process that records a synthetic episode at the control rate
and publishes, after every accepted ``write``, the index of that step in a small shared file
(an mmap'd counter survives the kill: it lives in the page cache, not in the process). The
parent SIGKILLs the child at a random moment, runs :func:`recover_interrupted` and compares the
steps in the recovered file with the steps the child had handed to the recorder.
"""

from __future__ import annotations

import argparse
import json
import mmap
import os
import random
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from storage.recording.reader import iter_steps
from storage.recording.recorder import DEFAULT_FLUSH_INTERVAL_S, EpisodeRecorder
from storage.recording.recovery import recover_interrupted
from storage.recording.synthetic import synthetic_meta, synthetic_step

_COUNTER = struct.Struct("<q")


@dataclass(frozen=True)
class KillRound:
    """One kill: steps handed to the recorder vs steps found after recovery."""

    submitted: int
    recovered: int
    lost: int
    lost_s: float
    contiguous: bool  # recovered steps are exactly 0..recovered-1 (a clean prefix)
    alive_s: float


@dataclass(frozen=True)
class KillReport:
    rounds: list[KillRound]
    hz: float
    flush_interval_s: float

    def as_dict(self) -> dict[str, object]:
        lost_s = [r.lost_s for r in self.rounds]
        return {
            "kills": len(self.rounds),
            "hz": self.hz,
            "flush_interval_s": self.flush_interval_s,
            "lost_steps_max": max(r.lost for r in self.rounds),
            "lost_steps_mean": statistics.fmean(r.lost for r in self.rounds),
            "lost_s_max": max(lost_s),
            "lost_s_mean": statistics.fmean(lost_s),
            "lost_s_median": statistics.median(lost_s),
            "steps_submitted_total": sum(r.submitted for r in self.rounds),
            "all_contiguous": all(r.contiguous for r in self.rounds),
            "rounds": [asdict(r) for r in self.rounds],
        }


def _child(directory: Path, counter_path: Path, hz: float, flush_interval_s: float) -> int:
    rng = np.random.default_rng(0)
    with open(counter_path, "r+b") as counter_file:
        counter = mmap.mmap(counter_file.fileno(), _COUNTER.size)
        recorder = EpisodeRecorder(directory / "episode.mcap", synthetic_meta(control_hz=hz),
                                   flush_interval_s=flush_interval_s)
        print("ready", flush=True)
        period = 1.0 / hz
        deadline = time.monotonic()
        index = 0
        while True:  # until killed
            if recorder.write(synthetic_step(index, rng)):
                _COUNTER.pack_into(counter, 0, index + 1)
            index += 1
            deadline += period
            time.sleep(max(0.0, deadline - time.monotonic()))


def kill_round(workdir: Path, *, hz: float, flush_interval_s: float, min_alive_s: float,
               max_alive_s: float, rng: random.Random) -> KillRound:
    """Record in a child, SIGKILL it after a random time, recover, count the loss."""
    workdir.mkdir(parents=True, exist_ok=True)
    counter_path = workdir / "submitted.counter"
    counter_path.write_bytes(_COUNTER.pack(0))
    child = subprocess.Popen(
        [sys.executable, "-m", "storage.recording.killtest", "child", "--dir", str(workdir),
         "--counter", str(counter_path), "--hz", str(hz),
         "--flush-interval", str(flush_interval_s)],
        stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None
        line = child.stdout.readline()
        if line.strip() != "ready":
            raise RuntimeError(f"recording child did not start (said {line!r})")
        alive = rng.uniform(min_alive_s, max_alive_s)
        time.sleep(alive)
        os.kill(child.pid, signal.SIGKILL)
    finally:
        child.wait(timeout=30)
    (submitted,) = _COUNTER.unpack(counter_path.read_bytes()[: _COUNTER.size])
    recovered = recover_interrupted(workdir)
    if len(recovered) != 1:
        raise RuntimeError(f"expected one interrupted recording, recovered {len(recovered)}")
    indices = [step.episode_step for step in iter_steps(recovered[0].path)]
    recovered[0].path.unlink()
    lost = submitted - len(indices)
    return KillRound(submitted=submitted, recovered=len(indices), lost=lost, lost_s=lost / hz,
                     contiguous=indices == list(range(len(indices))), alive_s=alive)


def run(kills: int, *, hz: float = 100.0, flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
        min_alive_s: float = 0.6, max_alive_s: float = 2.5, seed: int = 0,
        workdir: Path | None = None) -> KillReport:
    """``kills`` rounds of record → SIGKILL → recover."""
    rng = random.Random(seed)
    with tempfile.TemporaryDirectory(prefix="tandem-killtest-") as tmp:
        base = workdir or Path(tmp)
        rounds = [kill_round(base / f"round-{i}", hz=hz, flush_interval_s=flush_interval_s,
                             min_alive_s=min_alive_s, max_alive_s=max_alive_s, rng=rng)
                  for i in range(kills)]
    return KillReport(rounds=rounds, hz=hz, flush_interval_s=flush_interval_s)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m storage.recording.killtest",
                                     description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="mode")
    measure = sub.add_parser("measure", help="run the kill rounds and print a JSON report")
    measure.add_argument("--kills", type=int, default=20)
    measure.add_argument("--hz", type=float, default=100.0)
    measure.add_argument("--flush-interval", type=float, default=DEFAULT_FLUSH_INTERVAL_S)
    measure.add_argument("--seed", type=int, default=0)
    child = sub.add_parser("child", help="(internal) the process that records and gets killed")
    child.add_argument("--dir", type=Path, required=True)
    child.add_argument("--counter", type=Path, required=True)
    child.add_argument("--hz", type=float, required=True)
    child.add_argument("--flush-interval", type=float, required=True)
    args = parser.parse_args(argv)
    if args.mode == "child":
        return _child(args.dir, args.counter, args.hz, args.flush_interval)
    kills = getattr(args, "kills", 20)
    report = run(kills, hz=getattr(args, "hz", 100.0),
                 flush_interval_s=getattr(args, "flush_interval", DEFAULT_FLUSH_INTERVAL_S),
                 seed=getattr(args, "seed", 0))
    summary = report.as_dict()
    print(json.dumps({k: v for k, v in summary.items() if k != "rounds"}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
