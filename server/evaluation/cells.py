"""The cells of the Table I comparison: (session mode, operator device) pairs, and the seeds.

Neural Teleop's Table I compares its assisted system with VR input and with controller input
against pure teleoperation; Tandem adds the manual hand-over (a "grasp" button) between them.
Every cell plays the same seeds (a paired design): cell differences are then not differences of
scenes.
"""

from __future__ import annotations

from dataclasses import dataclass

from server.evaluation.errors import EvaluationError

TASKS: tuple[str, ...] = ("pick_place", "stack", "insertion")
OBJECT_SPLITS: tuple[str, ...] = ("train", "held_out")
"""The object splits a run's sessions may draw targets from (``object_split`` at session
creation); reports say which one was used."""


@dataclass(frozen=True)
class Cell:
    name: str
    mode: str
    device: str  # the simulated operator's device: "vr" (tracked hand) or "controller"


CELLS: dict[str, Cell] = {cell.name: cell for cell in (
    Cell("teleop-vr", "teleop", "vr"),
    Cell("assist-manual-vr", "assist-manual", "vr"),
    Cell("assist-neural-vr", "assist-neural", "vr"),
    Cell("assist-neural-controller", "assist-neural", "controller"),
    # Not in Table I: the controller's own teleop baseline, to tell a device effect from a
    # mode effect in the assist-neural-controller cell.
    Cell("teleop-controller", "teleop", "controller"),
    # Not in Table I either: DexGrasp Copilot's split authority (the operator's arm, the hand
    # policy's hand), compared with teleop on the same device (`summary.per_hour_table`).
    Cell("copilot-vr", "copilot", "vr"),
    Cell("copilot-controller", "copilot", "controller"),
)}
TABLE_I_CELLS: tuple[str, ...] = ("teleop-vr", "assist-manual-vr", "assist-neural-vr",
                                  "assist-neural-controller")
"""The default cells: Neural Teleop's Table I comparison (teleop and the grasp-policy modes;
``copilot`` is DexGrasp Copilot's comparison, so only ``all`` or its names run it)."""
BASELINE = "teleop-vr"
COPILOT_CELLS: tuple[str, ...] = ("copilot-vr", "copilot-controller")


def teleop_cell(device: str) -> str:
    """The teleop cell of a device: what a cell on that device is compared with per hour."""
    return f"teleop-{device}"


def parse_cells(text: str) -> tuple[Cell, ...]:
    """Comma-separated cell names (``table1``: the Table I cells, ``all``: every cell), in the
    order given."""
    keyword = text.strip()
    if keyword in ("all", "table1"):
        names = list(CELLS) if keyword == "all" else list(TABLE_I_CELLS)
    else:
        names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in CELLS]
    if unknown or not names:
        raise EvaluationError(f"unknown cell(s) {', '.join(unknown) or '(none given)'}; "
                              f"known: {', '.join(CELLS)}")
    if len(set(names)) != len(names):
        raise EvaluationError(f"a cell is named twice in {text!r}")
    return tuple(CELLS[n] for n in names)


def parse_tasks(text: str) -> tuple[str, ...]:
    if text.strip() == "all":
        names = list(TASKS)
    else:
        names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in TASKS]
    if unknown or not names:
        raise EvaluationError(f"unknown task(s) {', '.join(unknown) or '(none given)'}; "
                              f"known: {', '.join(TASKS)}")
    return tuple(dict.fromkeys(names))


def episode_seeds(first_seed: int, episodes: int) -> tuple[int, ...]:
    """The seeds every cell plays: ``first_seed`` .. ``first_seed + episodes - 1``."""
    if episodes < 1:
        raise EvaluationError("episodes must be >= 1")
    if first_seed < 0:
        raise EvaluationError("seeds must be >= 0")
    return tuple(range(first_seed, first_seed + episodes))


def seed_blocks(seeds: tuple[int, ...], block: int) -> list[tuple[int, ...]]:
    """Consecutive runs of seeds, at most ``block`` long: one session plays one block (episode i
    of a session resets with the session's seed + i, so a block must be consecutive)."""
    if block < 1:
        raise EvaluationError("block must be >= 1")
    blocks: list[tuple[int, ...]] = []
    for seed in seeds:
        if blocks and len(blocks[-1]) < block and blocks[-1][-1] + 1 == seed:
            blocks[-1] = (*blocks[-1], seed)
        else:
            blocks.append((seed,))
    return blocks
