#!/usr/bin/env bash
# The loop a survey pipeline runs, with nbvplan's simulator standing in for the drone:
# capture the start, then ask `nbvplan next` for the next view, fly there and capture it
# (here: `nbvplan capture`, which appends the frame to the folder's transforms.json), and
# repeat until `next` exits 3: the budget or --max-views is spent. Exit 4 (stuck: views are
# left, but none is safely reachable) ends the loop as an error, with next's reason.
#
#   examples/survey_loop.sh MESH FRAMES_DIR
#
# Options go through two variables (split on spaces):
#   CAPTURE_OPTS  sensor and scene of the simulated captures, e.g. "--width 256 --height 256 --depth-noise kinect"
#   NEXT_OPTS     policy and budget, e.g. "--policy vin --max-views 12 --time-budget 120 --clearance 1"
# A real survey replaces the `nbvplan capture` lines with its own flight and capture step.
set -euo pipefail
mesh=${1:?usage: survey_loop.sh MESH FRAMES_DIR}
frames=${2:?usage: survey_loop.sh MESH FRAMES_DIR}
# shellcheck disable=SC2086
read -r -a capture_opts <<< "${CAPTURE_OPTS:-}"
read -r -a next_opts <<< "${NEXT_OPTS:---max-views 10}"
next_json=$(mktemp)
trap 'rm -f "$next_json"' EXIT

nbvplan capture "$mesh" --base-views --out "$frames" "${capture_opts[@]}"
while true; do
  rc=0
  nbvplan next "$frames" --json "${next_opts[@]}" > "$next_json" || rc=$?
  if [ "$rc" -eq 3 ]; then
    break  # no next view: the survey is done
  elif [ "$rc" -eq 4 ]; then
    reason=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["stop_reason"])' "$next_json" 2>/dev/null || echo "see nbvplan next")
    echo "error: the survey is stuck after $(grep -c '"depth_file_path"' "$frames/transforms.json") frames: $reason" >&2
    exit 4
  elif [ "$rc" -ne 0 ]; then
    exit "$rc"
  fi
  nbvplan capture "$mesh" --pose "$next_json" --out "$frames" "${capture_opts[@]}"
done
echo "survey done: $(grep -c '"depth_file_path"' "$frames/transforms.json") frames in $frames" >&2
