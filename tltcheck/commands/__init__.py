"""Subcommands of ``tltcheck``: one module per area, each with ``register(subparsers)``."""
