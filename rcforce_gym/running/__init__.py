"""Running policies on scenarios: the one stepping loop over a batched core, and the benchmark's jobs in batches."""
