# Test scene 2: objects to pick, in order, and the group (dropbox) of each.
mover_node:
  ros__parameters:
    test_scene_num: 2
    pick_list:
      objects: [biscuits, soap, book, soap2, glue]
      groups: [green, green, red, red, red]
