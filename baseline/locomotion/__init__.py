"""Walking pattern generation: footsteps, ZMP preview control, swing feet, gait timeline."""
