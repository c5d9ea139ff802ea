"""Maps of the cooperative-transport room: specs, files, ROS maps, generator, feasibility."""
