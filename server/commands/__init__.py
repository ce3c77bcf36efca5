"""One module per `tandem` subcommand group.

Each module exposes ``register(subparsers)`` which adds its parser(s) and sets ``func`` on them
(``func(args) -> int`` returns the process exit code). ``server.cli`` discovers the modules, so
adding a command never means editing a central if/elif.
"""
