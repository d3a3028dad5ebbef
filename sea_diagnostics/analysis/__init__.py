"""Offline tools: the monitor's core run over recordings."""
