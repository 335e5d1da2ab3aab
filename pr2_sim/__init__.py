"""pr2_sim: a MuJoCo simulator of the PR2 tabletop pick-and-place task."""
