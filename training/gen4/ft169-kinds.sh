#!/usr/bin/env bash
# Generation 4's second candidate (issue 42): the data ablation's arm 169 (`small`, 70 epochs
# on the 169 training meshes) fine-tuned the way the shipped model was made (its joint stage
# alone, FT_* of training/gen3/schedule.sh: 12 epochs at 0.0003 halved at 8, seed 5), every
# sub-network trained (its noise estimator is its own, read by the auto rules through a
# calibration fitted afterwards: studies/src/noise_calibration.rs), on the 169 meshes (460
# copies drawn per epoch) and the kinds fine-tune's 32 kinds: generation 3's, four near-clean
# ones and the nine wide ones real depth scans measure like.
#   training/gen4/ft169-kinds.sh new | resume
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${FCL_BIN:-target/release/fcl-gpu}
# shellcheck source=../gen3/schedule.sh
. training/gen3/schedule.sh
SCAN_LEVELS=corr:0.9@10,corr:0.6@20,corr:0.5@5,view:0.6@10,view:0.3@5,view:0.5@10+axis:0.4,view:0.3@8+axis:0.3,axis:0.3,depth:0.6@8
DATA=../shared/data/train,../shared/data/train-extra
OUT=training/gen4/ft169-kinds.safetensors
CKPT=training/gen4/ft169-kinds.ckpt.safetensors
case "${1:-resume}" in
  new)
    exec nice -n 5 "$BIN" train --init training/gen4/ablation-169.safetensors --data "$DATA" \
      --epochs "$FT_EPOCHS" --samples "$GEN3_SAMPLES" --batch "$GEN3_BATCH" --lr "$FT_LR" \
      --halve-at "$FT_HALVE_AT" --val-max-faces "$GEN3_VAL_MAX_FACES" --seed "$FT_SEED" \
      --per-epoch 460 --out "$OUT" --levels "$NEXT_LEVELS,$SCAN_LEVELS" ${TIME_LIMIT:+--time-limit "$TIME_LIMIT"}
    ;;
  resume)
    exec nice -n 5 "$BIN" train --resume "$CKPT" --data "$DATA" --out "$OUT" \
      --val-max-faces "$GEN3_VAL_MAX_FACES" --force ${TIME_LIMIT:+--time-limit "$TIME_LIMIT"}
    ;;
  *) echo "usage: ft169-kinds.sh new|resume" >&2; exit 2 ;;
esac
