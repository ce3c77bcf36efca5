"""Benchmarks behind ``tandem bench``: one module per benchmark family.

``server.commands.bench`` adds ``tandem bench`` and discovers the modules here: each module that
defines ``register_subcommand(subparsers)`` contributes one ``tandem bench <name>`` subcommand
(``modules`` lives in `server.bench.modules`; a ``loop`` benchmark adds itself the same way, as
``server/bench/loop.py``, without touching the command module). Keep module imports cheap: they
run on every ``tandem --help``; import the simulator inside the benchmark functions.
"""
