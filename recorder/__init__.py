"""Sources of takes: synthetic demonstrator, importers, live recorder, recovery."""
