"""A real, small command with the contract of `tandem retrain`, for the job runner's tests.

``python retrain_command.py --task T --dataset ID [--sleep S] [--exit N] [--marker FILE]
[--broken]``: prints ``progress`` lines, appends its pid to ``--marker`` (how many times it
ran), sleeps, exits ``N`` when asked (2: "dataset too small", registering nothing), otherwise
registers the shipped ``task_<T>`` checkpoint as the next version (not promoted: the gate
decides; ``--broken``: with every weight zeroed, a loadable policy that cannot do the task) and
prints, last, the JSON object naming it. It reads and writes the server's storage
through the same ``TANDEM_*`` settings the job process passes on.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--task", required=True)
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--sleep", type=float, default=0.0)
    parser.add_argument("--exit", type=int, default=0)
    parser.add_argument("--marker")
    parser.add_argument("--broken", action="store_true")
    args = parser.parse_args()
    print(f"progress 0/2 training on {args.dataset}", flush=True)
    if args.marker:
        with open(args.marker, "a") as marker:
            marker.write(f"{os.getpid()}\n")
    time.sleep(args.sleep)
    if args.exit:
        print(f"dataset {args.dataset} has 0 episodes; needs 1", file=sys.stderr)
        return args.exit
    from policies.task.checkpoint import default_task_path
    from server.policies.storage_access import open_server_storage
    from server.policies.versions import register_checkpoint

    path = default_task_path(args.task)
    if args.broken:
        from dataclasses import replace

        from policies.checkpoints import load_checkpoint, save_checkpoint

        shipped = load_checkpoint(path, "task")
        zeroed = {k: v * 0 if v.is_floating_point() else v
                  for k, v in shipped.state_dict.items()}
        path = Path(tempfile.mkdtemp(prefix="tandem-broken-")) / "task.pt"
        save_checkpoint(path, replace(shipped, state_dict=zeroed))
    database, store = open_server_storage()
    try:
        kind = f"task_{args.task}"
        done = register_checkpoint(database, store, kind, path,
                                   {"stand_in": True, "dataset": args.dataset})
    finally:
        database.close()
    print(f"progress 2/2 registered {done.label}", flush=True)
    print(json.dumps({"policy_version_id": done.version_id, "label": done.label,
                      "dataset_hash": "", "metrics": {"stand_in": True}}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
