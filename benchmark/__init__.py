"""Orchestration: CLI, one run, the result store, the exact oracle, the demo."""
