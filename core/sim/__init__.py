"""The grass-mud simulator: world, meshes, ray-cast sensors, a Jackal, closed-loop trials and reports."""
