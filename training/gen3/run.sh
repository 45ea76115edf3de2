#!/usr/bin/env bash
# Generation 3's training runs (issue: accuracy generation 3). Start one once with
# `new [CONFIG]`; every later stretch resumes from the committed checkpoint with
# `resume [CONFIG]` (bit-exact). CONFIG is medium (the long run, the default), small or paper:
# the same data, seed and schedule, for the equal-samples comparison of the model sizes.
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${FCL_BIN:-target/release/fcl-gpu}
CONFIG=${2:-medium}
case "$CONFIG" in small | medium | paper) ;; *) echo "config: small, medium or paper" >&2; exit 2 ;; esac
OUT=training/gen3/fcl-$CONFIG-gen3.safetensors
CKPT=training/gen3/fcl-$CONFIG-gen3.ckpt.safetensors
# shellcheck source=schedule.sh
. training/gen3/schedule.sh
case "${1:-resume}" in
  new)
    exec nice -n 19 "$BIN" train --data ../shared/data/train --config "$CONFIG" \
      --epochs "$GEN3_EPOCHS" --samples "$GEN3_SAMPLES" --batch "$GEN3_BATCH" --lr "$GEN3_LR" \
      --halve-at "$GEN3_HALVE_AT" --val-max-faces "$GEN3_VAL_MAX_FACES" --seed "$GEN3_SEED" \
      --out "$OUT" --levels "$GEN3_LEVELS"
    ;;
  resume)
    exec nice -n 19 "$BIN" train --resume "$CKPT" --data ../shared/data/train --out "$OUT" \
      --val-max-faces "$GEN3_VAL_MAX_FACES" --force
    ;;
  *) echo "usage: run.sh new|resume [small|medium|paper]" >&2; exit 2 ;;
esac
