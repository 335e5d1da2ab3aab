# Test scene 1: objects to pick, in order, and the group (dropbox) of each.
mover_node:
  ros__parameters:
    test_scene_num: 1
    pick_list:
      objects: [biscuits, soap, soap2]
      groups: [green, green, red]
