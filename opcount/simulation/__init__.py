"""Stage 7, simulation: plant, controllers, trajectories and the closed-loop run."""
