"""Mutation harness: realistic planted bugs kept as data (mutants.toml) and a runner (run.py)."""
