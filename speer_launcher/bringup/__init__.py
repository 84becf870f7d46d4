"""Bring up the launcher graph from one YAML: composed in one process, or as separate processes."""
