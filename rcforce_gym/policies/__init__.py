"""The policies a benchmark runs: each declared once in the registry, and the specs any process builds them from."""
