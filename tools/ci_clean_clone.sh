#!/usr/bin/env bash
# Run CI (.ci/run) on a clean clone of this checkout's HEAD, as CI runs it on main: a green run in your own
# tree can hide an uncommitted file or a missing install step.
#   tools/ci_clean_clone.sh [DIR]    DIR: where to clone (default: a new temporary folder, kept if CI fails)
set -euo pipefail
repo=$(git -C "$(dirname "$0")" rev-parse --show-toplevel)
dir=${1:-$(mktemp -d -t encircle-ci-XXXXXX)}
if [ -e "$dir/.git" ]; then
  echo "tools/ci_clean_clone.sh: $dir already holds a clone; give a new folder" >&2
  exit 2
fi
git clone --quiet "$repo" "$dir"
echo "CI on a clean clone of $(git -C "$repo" rev-parse --short HEAD) in $dir"
start=$(date +%s)
if (cd "$dir" && CI=true bash .ci/run); then
  echo "CI passed in $(($(date +%s) - start)) s"
  if [ -z "${1:-}" ]; then rm -rf "$dir"; fi
else
  status=$?
  echo "CI failed (exit $status) after $(($(date +%s) - start)) s; the clone stays in $dir" >&2
  exit "$status"
fi
