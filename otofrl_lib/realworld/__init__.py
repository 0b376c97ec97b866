"""Real pedestrian data and robot logs: readers and replay."""
