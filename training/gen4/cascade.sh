#!/usr/bin/env bash
# Issue 42, item 4: the second model of a cascade. The shipped model's M_g fine-tuned the way
# it was made (its joint stage, FT_* of training/gen3/schedule.sh; --freeze noise,classifier,
# so the noise estimator the auto rules read stays as shipped) on what one plain pass of the
# shipped model leaves of each noisy copy (--cascade builtin), on the 169 training meshes
# (460 copies per epoch) and generation 3's kinds plus the near-clean ones (NEXT_LEVELS).
# Measure it as pass 1 with the built-in model and the later passes with this one, against
# today's repeat of one model, on the 38 validation meshes (docs/training.md, "A cascade").
#   training/gen4/cascade.sh new | resume
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${FCL_BIN:-target/release/fcl-gpu}
# shellcheck source=../gen3/schedule.sh
. training/gen3/schedule.sh
DATA=../shared/data/train,../shared/data/train-extra
OUT=training/gen4/cascade.safetensors
CKPT=training/gen4/cascade.ckpt.safetensors
case "${1:-resume}" in
  new)
    exec nice -n 5 "$BIN" train --init builtin --freeze noise,classifier --cascade builtin \
      --data "$DATA" --epochs "$FT_EPOCHS" --samples "$GEN3_SAMPLES" --batch "$GEN3_BATCH" \
      --lr "$FT_LR" --halve-at "$FT_HALVE_AT" --val-max-faces "$GEN3_VAL_MAX_FACES" --seed "$FT_SEED" \
      --per-epoch 460 --out "$OUT" --levels "$NEXT_LEVELS" ${TIME_LIMIT:+--time-limit "$TIME_LIMIT"}
    ;;
  resume)
    exec nice -n 5 "$BIN" train --resume "$CKPT" --data "$DATA" --out "$OUT" \
      --val-max-faces "$GEN3_VAL_MAX_FACES" --force ${TIME_LIMIT:+--time-limit "$TIME_LIMIT"}
    ;;
  *) echo "usage: cascade.sh new|resume" >&2; exit 2 ;;
esac
