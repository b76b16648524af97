"""annotate: see DESIGN.md."""
