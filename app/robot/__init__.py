"""robot: see docs/architecture.md."""
