# Test scene 2 of the reference task: 5 objects on the front table.
name: test2
number: 2
layout: tabletop
objects:
  - {name: biscuits, pose: [0.57, -0.246, 0.61, -0.82]}
  - {name: book, pose: [0.59, 0.28, 0.61, 0.0]}
  - {name: glue, pose: [0.634, 0.132, 0.6095, 0.0]}
  - {name: soap, pose: [0.56, 0.0, 0.61, 0.0]}
  - {name: soap2, pose: [0.46, 0.225, 0.6125, 0.0]}
