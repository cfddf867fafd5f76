#!/usr/bin/env bash
# The `paper` profile of `cargo xtask reproduce` as two Slurm job arrays
# over a shared folder: wave 0 (trainings and baseline tests, which need
# nothing), then wave 1 (tests of the learned policies) once wave 0 is done,
# then one job that builds the report. Submit from the repository's root:
#   PROFILE=paper OUT=/shared/maasa docs/cluster/slurm.sh
# Every stage is resumable: a preempted or failed task is resubmitted with
# the same index and continues from its last checkpoint.
set -euo pipefail
PROFILE="${PROFILE:-paper}"
OUT="${OUT:?set OUT to a folder every node sees}"
XTASK="${XTASK:-$PWD/target/release/xtask}"
cargo build --release -p xtask

list() { "$XTASK" reproduce --profile "$PROFILE" --list-stages --json; }
indices() { list | python3 -c "import json,sys; print(','.join(str(s['index']) for s in json.load(sys.stdin) if s['wave']==$1))"; }

job() {  # job NAME ARRAY [DEPENDENCY]
  sbatch --parsable --job-name="maasa-$1" ${3:+--dependency=afterok:$3} \
    --array="$2" --cpus-per-task=2 --time=48:00:00 --requeue \
    --wrap="$XTASK reproduce --profile $PROFILE --out $OUT --quiet --stage-index \$SLURM_ARRAY_TASK_ID"
}
w0=$(job wave0 "$(indices 0)")
w1=$(job wave1 "$(indices 1)" "$w0")
sbatch --job-name=maasa-report --dependency=afterok:"$w1" --cpus-per-task=2 \
  --wrap="$XTASK reproduce --profile $PROFILE --out $OUT --collect --quiet"
echo "submitted: wave 0 = $w0, wave 1 = $w1"
