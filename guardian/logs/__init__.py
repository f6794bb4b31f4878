"""Logs that lose nothing: standard .tlog telemetry logs and JSON-lines decision logs."""
