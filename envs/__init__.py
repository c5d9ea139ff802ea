"""The simulation: the Nao model, the scene, maps, sensors and the PettingZoo env ``cotransport_v0``."""
