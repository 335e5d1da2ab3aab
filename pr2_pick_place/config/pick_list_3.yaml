# Test scene 3: objects to pick, in order, and the group (dropbox) of each.
# soap2 is green here, red in scenes 1 and 2.
mover_node:
  ros__parameters:
    test_scene_num: 3
    pick_list:
      objects: [sticky_notes, book, snacks, biscuits, eraser, soap2, soap, glue]
      groups: [red, red, green, green, red, green, green, red]
