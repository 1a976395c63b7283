"""Handlers of the command-line subcommands; each module adds its parser with ``register(subparsers)``."""
