"""Subcommands of ``quad-mpc``: one module each, with ``register(subparsers)``."""
