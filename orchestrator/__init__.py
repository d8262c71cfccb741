"""The engine: `spotter` CLI, site files, tree loading and validation, tick loop, run records."""
