"""The tactile test's conditions and the seed's figures for them (cheap to import: the CLI
lists them without loading the simulator)."""

from __future__ import annotations

CONDITIONS = ("no-force", "resultant-force", "learned", "learned-no-force")
DEFAULT_CONDITIONS = ("no-force", "resultant-force", "learned")
SEED_TABLE_II = {"no-force": 0.21, "resultant-force": 0.70, "learned": 0.90}
"""The seed's hardware figures (10 everyday objects x 10 trials): no tactile input, the
resultant-force feature, and both tactile features; our learned policy stands in the third row
(its only tactile input is the resultant force, there is no tactile image in simulation)."""
