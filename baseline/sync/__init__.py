"""Synchronisation stages: synchronised reflections (Eqs. 8-10) and visual feedback (Eqs. 11-15)."""
