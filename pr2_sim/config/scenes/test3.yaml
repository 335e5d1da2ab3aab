# Test scene 3 of the reference task: 8 objects on the front table; the snacks box
# stands slightly tilted and the glue is small and partly hidden.
name: test3
number: 3
layout: tabletop
objects:
  - {name: biscuits, pose: [0.59, -0.23, 0.61, 0.0]}
  - {name: book, pose: [0.5, 0.08, 0.61, -1.76]}
  - {name: eraser, pose: [0.6, 0.2655, 0.615, 0.0]}
  - {name: glue, pose: [0.6199, 0.1301, 0.6095, 0.0]}
  - {name: snacks, pose: [0.4176, -0.3612, 0.61, 0.0], roll: 0.016, pitch: -0.028}
  - {name: soap, pose: [0.68, 0.0, 0.61, 0.1]}
  - {name: soap2, pose: [0.46, -0.05, 0.6125, -1.57]}
  - {name: sticky_notes, pose: [0.45, 0.22, 0.61, 0.0]}
