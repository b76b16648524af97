"""baselines: see DESIGN.md."""
