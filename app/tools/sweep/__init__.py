"""Batch sweeps: ``python main.py sweep SPEC.toml`` runs a grid or list of headless sessions locally or on Dask.

spec (TOML -> runs and their keys) < task (one run on a worker) < progress < runner (backends, run folders,
resume) < results (table) < plots < grouped (report) < main (the subcommand); bench (``bench sweep``).
See docs/sweeps.md.
"""
