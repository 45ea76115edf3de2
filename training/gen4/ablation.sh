#!/usr/bin/env bash
# Generation 4's data ablation (issue 42): `small`, generation 3's schedule and seed, the
# same samples per epoch (460 noisy copies × 160 centre faces), trained on the 20 training
# meshes of ../shared/data/train (ARM 20: every (mesh, kind) copy each epoch) or on those and
# the 149 of ../shared/data/train-extra (ARM 169: 460 copies drawn per epoch from the
# 169 × 23 grid). Validation during training: the held-out cow, joint, star, lucy; the
# verdict: `fcl-gpu eval` over the 38 validation meshes (docs/training.md).
#   training/gen4/ablation.sh new 20|169      start an arm
#   training/gen4/ablation.sh resume 20|169   continue it from its checkpoint (bit-exact)
# CONFIG=medium trains that size instead (item 5's question: does `medium` pull away from
# `small` on the 169 meshes?), written as ablation-169-medium.*.
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${FCL_BIN:-target/release/fcl-gpu}
ARM=${2:-20}
# shellcheck source=../gen3/schedule.sh
. training/gen3/schedule.sh
PER_EPOCH=460
case "$ARM" in
  20) DATA=../shared/data/train ;;
  169) DATA=../shared/data/train,../shared/data/train-extra ;;
  *) echo "arm: 20 or 169" >&2; exit 2 ;;
esac
CONFIG=${CONFIG:-small}
NAME=ablation-$ARM
[ "$CONFIG" = small ] || NAME=$NAME-$CONFIG
OUT=training/gen4/$NAME.safetensors
CKPT=training/gen4/$NAME.ckpt.safetensors
case "${1:-resume}" in
  new)
    exec nice -n 15 "$BIN" train --data "$DATA" --config "$CONFIG" \
      --epochs "$GEN3_EPOCHS" --samples "$GEN3_SAMPLES" --batch "$GEN3_BATCH" --lr "$GEN3_LR" \
      --halve-at "$GEN3_HALVE_AT" --val-max-faces "$GEN3_VAL_MAX_FACES" --seed "$GEN3_SEED" \
      --per-epoch "$PER_EPOCH" --out "$OUT" --levels "$NEXT_LEVELS" ${TIME_LIMIT:+--time-limit "$TIME_LIMIT"}
    ;;
  resume)
    exec nice -n 15 "$BIN" train --resume "$CKPT" --data "$DATA" --out "$OUT" \
      --val-max-faces "$GEN3_VAL_MAX_FACES" --force ${TIME_LIMIT:+--time-limit "$TIME_LIMIT"}
    ;;
  *) echo "usage: ablation.sh new|resume 20|169" >&2; exit 2 ;;
esac
