"""`tandem eval modes`: Neural Teleop's Table I with simulated operators through a real server.

`cells` names what is compared (mode x device) and the paired seeds, `harness` plays them
through a `tandem serve` it starts, `records` keeps every episode as it finishes (JSONL),
`stats` and `summary` turn the records into the table, `report` into the command's output.
"""

DEFAULT_PATIENCE_S = 60.0
"""How long the simulated person tries one episode before giving up (marks it failed). The
operator's own default (90 s) is for demos; a minute per attempt keeps a 30-episode cell within
an evaluation's time and is still three times a typical successful episode (~15-20 s)."""
