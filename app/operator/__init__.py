"""operator: see docs/architecture.md."""
