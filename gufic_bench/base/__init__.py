"""The package's plumbing, below everything else: the benchmark's errors and one-line notices,
typed reads of TOML tables, the entry-point registries, where the built-in data lives, and atomic
file writes. Imports nothing of gufic_bench."""
