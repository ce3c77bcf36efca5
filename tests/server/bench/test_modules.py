"""`tandem bench modules`: statistics, one real run of each benchmark kind, the CLI surface."""

from __future__ import annotations

import json

import numpy as np
import pytest

from server.bench.modules import (
    IK_TARGET_MS,
    ModuleTiming,
    bench_ik,
    bench_retarget,
    format_table,
    summarise,
    time_calls,
)
from server.cli import main


def test_summarise_reports_median_and_p99_in_milliseconds() -> None:
    durations = np.arange(1, 101) * 1e-3  # 1 ms .. 100 ms
    timing = summarise("ik_step", "panda", durations, IK_TARGET_MS)
    assert timing.calls == 100
    assert timing.median_ms == pytest.approx(50.5)
    assert timing.p99_ms == pytest.approx(99.01)
    assert timing.meets_target is False
    assert summarise("x", "y", np.full(5, 1e-4), 0.21).meets_target is True
    assert summarise("x", "y", np.full(5, 1e-4)).meets_target is None


def test_time_calls_counts_only_timed_calls_after_warmup() -> None:
    seen: list[int] = []
    durations = time_calls(seen.append, repeats=7, warmup=3)
    assert durations.shape == (7,) and np.all(durations >= 0.0)
    assert seen == list(range(10))
    with pytest.raises(ValueError):
        time_calls(seen.append, repeats=0)


def test_ik_and_retarget_benchmarks_run() -> None:
    ik = bench_ik("xarm7_ability", repeats=5)
    retarget = bench_retarget(repeats=5)
    for timing in (ik, retarget):
        assert timing.calls == 5 and 0.0 < timing.median_ms <= timing.p99_ms
        assert timing.target_ms is not None


def test_table_lists_every_result() -> None:
    results = [ModuleTiming("ik_step", "panda", 3, 0.1, 0.2, 0.21),
               ModuleTiming("sim_step", "stack/panda", 3, 1.0, 2.0)]
    table = format_table(results)
    assert "median ms" in table and "stack/panda" in table and "ok" in table


def test_cli_json_covers_ik_sim_step_and_points(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["bench", "modules", "--json", "--repeats", "3", "--tasks", "stack",
                 "--robots", "panda"])
    assert code == 0
    payload = json.loads(capsys.readouterr().out)
    modules = {(r["module"], r["variant"]) for r in payload["results"]}
    policy_rows = {m for m in modules if m[0] in ("switcher_step", "grasp_propose")}
    assert modules - policy_rows == {("ik_step", "panda"), ("sim_step", "stack/panda"),
                                     ("object_points", "stack (512 pts)")}
    # The learned modules are timed with the shipped checkpoints, named by their versions.
    assert {m[0] for m in policy_rows} == {"switcher_step", "grasp_propose"}
    assert all(variant.startswith("weights ") for _, variant in policy_rows)
    assert payload["repeats"] == 3 and payload["machine"]["cpu_count"] >= 1


def test_cli_rejects_unknown_task_before_measuring(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "modules", "--tasks", "juggling"]) == 1
    assert "juggling" in capsys.readouterr().err
