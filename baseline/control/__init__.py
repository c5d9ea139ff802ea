"""Whole-body control: tasks, Eq. 17 limits, the strict two-level QP cascade, joint PID."""
