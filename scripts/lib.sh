# Shared by scripts/test, scripts/demo and scripts/build. Source, don't run.
# shellcheck shell=bash

HAND_IK_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# The catkin workspace the scripts build in. Its src/hand_ik links to this repository.
# Hidden (a dot folder): roslaunch searches the package folder recursively, following
# links, and skips dot folders; a visible ws/ would be found again through the link back
# to the repository. rosrun's `find -L` does not skip them: use the install space (as
# README says) for rosrun.
HAND_IK_WS="${HAND_IK_WS:-$HAND_IK_ROOT/.ws}"
HAND_IK_JOBS="${HAND_IK_JOBS:-$(nproc)}"

# catkin needs Debian's python3 (with catkin_pkg), not a pyenv one earlier on PATH.
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:$PATH"
export PYTHONNOUSERSITE=1
unset PYTHONPATH PYENV_VERSION

log() { printf '\033[1m[hand_ik]\033[0m %s\n' "$*" >&2; }
die() { log "error: $*"; exit 1; }

# Install the Debian packages of scripts/deps.txt that are missing.
ensure_deps() {
  local want missing=()
  mapfile -t want < <(grep -v '^\s*#' "$HAND_IK_ROOT/scripts/deps.txt" | grep -v '^\s*$')
  local pkg
  for pkg in "${want[@]}"; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
  done
  if [ ${#missing[@]} -eq 0 ]; then
    log "all ${#want[@]} Debian packages present"
    return 0
  fi
  log "installing ${#missing[@]} missing Debian packages: ${missing[*]}"
  local sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -q || die "apt-get update failed"
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}" \
    || die "apt-get install failed"
}

# Create the workspace (once) and build both packages in Release, devel and install spaces.
# Extra arguments go to CMake, e.g. -DHAND_IK_SANITIZE=ON.
build_ws() {
  mkdir -p "$HAND_IK_WS/src"
  if [ ! -e "$HAND_IK_WS/src/hand_ik" ]; then
    ln -s "$HAND_IK_ROOT" "$HAND_IK_WS/src/hand_ik"
  fi
  log "building in $HAND_IK_WS (Release, $HAND_IK_JOBS jobs)"
  (cd "$HAND_IK_WS" && catkin_make --source src -DCMAKE_BUILD_TYPE=Release \
      -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=ON "$@" \
      -j"$HAND_IK_JOBS" install) || die "build failed"
}

# Source a workspace setup file without tripping 'set -u'.
source_setup() {
  set +u
  # shellcheck disable=SC1090
  source "$1"
  set -u
}

# Start a ROS master on a free random local port and wait until it answers; sets and
# exports ROS_MASTER_URI and ROS_HOSTNAME, and sets MASTER_PID (the caller stops it).
# A master that exits (its port taken) is retried on another port; one that does not
# answer within 90 s (a loaded machine) is an error naming its log.
start_master() {
  local log_file="$1" attempt port deadline
  export ROS_HOSTNAME=127.0.0.1
  for attempt in 1 2 3 4 5; do
    port=$((20000 + RANDOM % 20000))
    export ROS_MASTER_URI="http://127.0.0.1:$port"
    roscore -p "$port" >"$log_file" 2>&1 &
    MASTER_PID=$!
    deadline=$(($(date +%s) + 90))
    while kill -0 "$MASTER_PID" 2>/dev/null; do
      # /run_id is set by roslaunch once the master and rosout are up.
      rosparam get /run_id >/dev/null 2>&1 && return 0
      if [ "$(date +%s)" -ge "$deadline" ]; then
        kill -INT "$MASTER_PID" 2>/dev/null || true
        cat "$log_file" >&2
        die "the ROS master on port $port did not answer within 90 s (log above: $log_file)"
      fi
      sleep 0.2
    done
    wait "$MASTER_PID" 2>/dev/null || true
    log "the ROS master on port $port exited at start-up (attempt $attempt; port taken?), trying another port"
  done
  cat "$log_file" >&2
  die "no ROS master could be started (log above: $log_file)"
}
