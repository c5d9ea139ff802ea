"""The paper's pipeline as a scripted policy: planning, perception, sync, locomotion, control."""
