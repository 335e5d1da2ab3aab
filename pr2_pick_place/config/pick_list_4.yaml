# Scene 4, the course's challenge world (config/scenes/challenge.yaml): the course has no pick
# list for it (recognising all eight is its goal); this one picks every object, the left
# wing's into the left arm's (red) bin, the right wing's into the right arm's (green) bin
# (config/dropbox_challenge.yaml). Every object is beside the robot: it turns to each wing
# and back before planning, as the course's robot does.
mover_node:
  ros__parameters:
    test_scene_num: 4
    pick_list:
      objects: [biscuits, book, eraser, glue, snacks, soap, soap2, sticky_notes]
      groups: [red, red, red, red, green, green, green, green]
    turn_to_look: [1.57, -1.57, 0.0]
