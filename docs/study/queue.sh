#!/usr/bin/env bash
# The convergence study's runs, one after another, each resumable.
# Each line of queue.txt is `NAME ARGS...` for `xtask train`; a finished run
# leaves logs/NAME.done, a failed one logs/NAME.failed. Outputs go to
# $STUDY_DIR (default out/study), outside git.
#   cargo build --release -p xtask && docs/study/queue.sh [NAME...]
# With NAMEs, only those lines run, in the order of queue.txt.
set -u
here="$(cd "$(dirname "$0")" && pwd)"
XTASK="${XTASK:-$here/../../target/release/xtask}"
STUDY_DIR="${STUDY_DIR:-$here/../../out/study}"
mkdir -p "$STUDY_DIR/runs" "$STUDY_DIR/logs"
cd "$STUDY_DIR"
while read -r name args; do
  [ -z "${name:-}" ] && continue
  [[ "$name" == \#* ]] && continue
  if [ $# -gt 0 ] && [[ " $* " != *" $name "* ]]; then continue; fi
  [ -e "logs/$name.done" ] || [ -e "logs/$name.failed" ] && continue
  start=$(date +%s)
  # shellcheck disable=SC2086
  if MIMALLOC_PURGE_DELAY=-1 "$XTASK" train $args --out "runs/$name" --resume >> "logs/$name.log" 2>&1; then
    echo "$(( $(date +%s) - start ))" > "logs/$name.done"
  else
    echo "$(( $(date +%s) - start ))" > "logs/$name.failed"
  fi
done < "$here/queue.txt"
