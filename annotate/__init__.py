"""annotate: local web tools for 6D pose labels and affordance labels (server, stores, web front-end)."""
