"""The pick-and-place nodes: the mover and the collision map."""
