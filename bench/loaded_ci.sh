#!/usr/bin/env bash
# The CI on a loaded machine (issue 28): two busy processes per core, then .ci/run
# (a fresh install and the whole test suite), then the busy processes are stopped by
# their PIDs. The suite must pass like this: no unit test may depend on wall time.
#
# Usage: bench/loaded_ci.sh [PER_CORE]   (default 2 busy processes per core)
set -euo pipefail
cd "$(dirname "$0")/.."

per_core=${1:-2}
cores=$(nproc)
pids=()
stop() {
  for pid in "${pids[@]}"; do
    kill "$pid" 2>/dev/null || true
  done
  wait "${pids[@]}" 2>/dev/null || true
}
trap stop EXIT

for _ in $(seq 1 $((per_core * cores))); do
  # a pure CPU spin at normal priority, as another user's job would be
  bash -c 'while :; do :; done' &
  pids+=("$!")
done
echo "loaded_ci: ${#pids[@]} busy processes on ${cores} cores (PIDs ${pids[*]})"
uptime

start=$(date +%s)
status=0
.ci/run || status=$?
echo "loaded_ci: .ci/run exited ${status} after $(($(date +%s) - start)) s under load"
uptime
exit "$status"
