# Scene 4, the course's challenge world (config/scenes/challenge.yaml): the course has no pick
# list for it (recognising all eight is its goal); this one picks every object, the left
# wing's into the left arm's (red) bin, the right wing's into the right arm's (green) bin
# (config/dropbox_challenge.yaml). Every object is beside the robot: it turns to each wing
# and back before planning, as the course's robot does, and turns to a wing again for each
# pick (the simulator's pick-place does). The order is the bins' and the wings': the eraser
# stands where the biscuits box, pulled out from under the upper slab, comes back to, so it
# goes first; the snacks box (0.235 m) stands up out of its bin, so it goes last, onto the
# others, rather than under soap and sticky notes falling onto its top.
mover_node:
  ros__parameters:
    test_scene_num: 4
    pick_list:
      objects: [eraser, biscuits, book, glue, soap2, soap, sticky_notes, snacks]
      groups: [red, red, red, red, green, green, green, green]
    turn_to_look: [1.57, -1.57, 0.0]
