"""`python -m pr2_perception.tools.ros2cli ...` is the same as `ros2 ...`."""
from . import main

raise SystemExit(main())
