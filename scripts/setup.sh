#!/usr/bin/env bash
# One-command environment: system packages, a venv with ROS 2 Jazzy from wheels,
# and a colcon build of the interfaces and this package into the venv prefix,
# so that `. .venv/bin/activate` is all a user needs afterwards.
# Idempotent: every step is skipped when its inputs have not changed.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
VENV=$ROOT/.venv
STAMPS=$VENV/.stamps
say() { printf '[setup] %s\n' "$*"; }

# 1. System libraries: libusb for open3d; EGL + Mesa for headless MuJoCo rendering;
# chromium for test_viewer.py's headless browser.
APT_PACKAGES="libusb-1.0-0 libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 chromium"
missing=$(for p in $APT_PACKAGES; do dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || echo "$p"; done)
if [ -n "$missing" ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "[setup] missing system packages: $missing" >&2
    echo "[setup] run:  sudo apt-get update && sudo apt-get install -y $missing" >&2
    exit 1
  fi
  say "installing system packages: $missing"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
fi

# 2. The virtual environment and pinned Python packages.
[ -x "$VENV/bin/python" ] || { say "creating $VENV"; python3 -m venv "$VENV"; }
mkdir -p "$STAMPS"
PY=$VENV/bin/python
req_hash=$(cat requirements.txt constraints.txt | sha256sum | cut -c1-16)
if [ "$(cat "$STAMPS/requirements" 2>/dev/null)" != "$req_hash" ]; then
  say "installing Python packages (pinned in constraints.txt)"
  "$PY" -m pip install -q -r requirements.txt -c constraints.txt
  echo "$req_hash" > "$STAMPS/requirements"
  rm -f "$STAMPS/build"   # new ROS wheels: rebuild against them
fi

# 3. The ROS wheels' CMake exports name the include dirs of the machine that
# built them; point them at this venv's Python and NumPy headers.
"$PY" scripts/fix_wheel_cmake_paths.py "$VENV"

# 4. colcon build into the venv prefix: the interfaces as a normal install (so
# nothing in the venv points into build/), our Python packages with --symlink-install
# (a develop install: edits to the sources take effect without rebuilding).
PACKAGES='pr2_perception pr2_pick_place pr2_sim pr2_tools ros2_subset'
colcon_build() {
  (
    export AMENT_PREFIX_PATH=$VENV CMAKE_PREFIX_PATH=$VENV PATH=$VENV/bin:$PATH
    "$VENV/bin/colcon" --log-base build/log build --merge-install \
      --install-base "$VENV" --build-base build "$@" \
      --cmake-args "-DPython3_EXECUTABLE=$PY" -DBUILD_TESTING=OFF
  ) >> build/colcon.log 2>&1 || {
    tail -40 build/colcon.log >&2
    echo "[setup] colcon build failed, full log: build/colcon.log" >&2
    exit 1
  }
}
mkdir -p build
# tf2_msgs (/tf, /tf_static) and vision_msgs (pr2/detections_3d): a full ROS install
# has them, the wheels do not, so ours is built when one does not import. Once built
# here ($STAMPS/<package>) it imports from the venv itself, so from then on the stamp
# decides.
STANDARD_INTERFACES='tf2_msgs vision_msgs'
INTERFACES=interfaces/pr2_perception_interfaces
IMPORTS=pr2_perception_interfaces.msg
for p in $STANDARD_INTERFACES; do
  if [ -e "$STAMPS/$p" ] || ! (cd / && "$PY" -c "import $p.msg") 2>/dev/null; then
    INTERFACES="$INTERFACES interfaces/$p"
    IMPORTS="$IMPORTS, $p.msg"
  fi
done
# shellcheck disable=SC2086  # one name per word
src_hash=$(cat $(for p in $PACKAGES; do echo $p/package.xml $p/setup.py $p/setup.cfg; done) \
  $(for i in $INTERFACES; do find "$i" -type f | LC_ALL=C sort; done) | sha256sum | cut -c1-16)
if [ "$(cat "$STAMPS/build" 2>/dev/null)" != "$src_hash" ] \
   || ! (cd / && "$PY" -c "import $IMPORTS, pr2_perception.paths, pr2_tools.demo") 2>/dev/null; then
  say "building interfaces ($INTERFACES) and packages with colcon (log: build/colcon.log)"
  : > build/colcon.log
  # shellcheck disable=SC2086  # one path per word
  colcon_build --paths $INTERFACES
  for p in $STANDARD_INTERFACES; do
    case " $INTERFACES " in *" interfaces/$p "*) touch "$STAMPS/$p" ;; esac
  done
  # shellcheck disable=SC2086
  colcon_build --symlink-install --paths $PACKAGES
  echo "$src_hash" > "$STAMPS/build"
fi

# colcon's develop install relies on its own setup scripts to put its build
# folder (links to our sources plus the package metadata, which the entry
# points need) on PYTHONPATH; a .pth file does the same for the venv.
SITE=$("$PY" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")

for p in $PACKAGES; do echo "$ROOT/build/$p"; done > "$SITE/pr2_perception_checkout.pth"

# 5. Our executables on PATH (ament puts them in lib/<package> for `ros2 run`).
for exe in $(for p in $PACKAGES; do echo "$VENV/lib/$p/"*; done); do
  ln -sf "$exe" "$VENV/bin/$(basename "$exe")"
done

# 6. A `ros2` command: the real ros2cli wins when it is installed.
if ! "$PY" -c "import ros2cli" 2>/dev/null && ! PATH=${PATH//$VENV\/bin:/} command -v ros2 >/dev/null; then
  cat > "$VENV/bin/ros2" <<SH
#!$PY
"""ros2 (pr2_perception subset): installed because no ros2cli was found."""
from ros2_subset import main
raise SystemExit(main())
SH
  chmod +x "$VENV/bin/ros2"
fi

# 7. Compile the perception kernels (Numba, cached next to their source) now, so the
# first node or test started does not spend seconds compiling them. Numba's cache is
# keyed by each source file's modification time and size, and so is this step's stamp;
# the stamp covers the warm-up functions' files too, since they decide what is compiled
# (test_kernels checks that these calls compile every kernel).
KERNEL_SOURCES=$(grep -rlE --include='*.py' '@njit|^def (warm_up|compile_kernels|compile_decoder)\(' \
  pr2_perception/pr2_perception pr2_sim/pr2_sim | LC_ALL=C sort)
# shellcheck disable=SC2086  # the list is split on purpose
kernel_hash=$( (stat -c '%n %Y %s' $KERNEL_SOURCES; cat "$STAMPS/requirements") | sha256sum | cut -c1-16)
if [ "$(cat "$STAMPS/kernels" 2>/dev/null)" != "$kernel_hash" ]; then
  say "compiling the Numba kernels"
  "$PY" -c "from pr2_perception.pipeline import warm_up; from pr2_perception.ros.pointcloud2 import compile_decoder
from pr2_sim.camera import compile_kernels
warm_up(); compile_decoder(); compile_kernels()"
  echo "$kernel_hash" > "$STAMPS/kernels"
fi

# 8. Activation sets the ROS environment the wheels need. The block is the last
# thing in `activate`; it is rewritten whenever its text changes, so an existing
# venv gets new settings too.
ENV_BLOCK=$(cat <<SH
# pr2_perception environment (added by scripts/setup.sh)
export AMENT_PREFIX_PATH="$VENV"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export MUJOCO_GL=\${MUJOCO_GL:-egl}
# Our graphs stay on this machine and off everyone's default domain 0
# (pr2_perception.ros.process.DEFAULT_DOMAIN_ID); a value you set wins.
export ROS_DOMAIN_ID=\${ROS_DOMAIN_ID:-73}
export ROS_AUTOMATIC_DISCOVERY_RANGE=\${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
SH
)
if [ "$(sed -n '/^# pr2_perception environment/,$p' "$VENV/bin/activate")" != "$ENV_BLOCK" ]; then
  sed -i '/^# pr2_perception environment/,$d' "$VENV/bin/activate"
  printf '%s\n' "$ENV_BLOCK" >> "$VENV/bin/activate"
fi
say "ready: . .venv/bin/activate"
