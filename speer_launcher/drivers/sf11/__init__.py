"""LightWare SF11/C laser rangefinder: ASCII parser and backends."""
