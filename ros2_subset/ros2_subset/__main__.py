"""`python -m ros2_subset ...` is the same as `ros2 ...`."""
from . import main

raise SystemExit(main())
