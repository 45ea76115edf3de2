#!/usr/bin/env bash
# Generation 4's next long run (issue 42, item 5's decision): `medium`'s classifier and M_g
# with `small`'s noise-estimator sizes (training/gen4/medium-mn.json), the built-in model's
# noise estimator spliced in and kept (--freeze noise), so the auto rules read it as they
# were fitted to, without a calibration. The data ablation's schedule (its M_n stage
# skipped: M_n is given), the 169 training meshes, 460 copies per epoch, and the 32 kinds of
# the model for long thin triangles. The starting point, made once:
#   fcl-gpu model init --config training/gen4/medium-mn.json --seed 3 -o init.safetensors
#   fcl-gpu model convert assets/models/fcl-small.safetensors -o builtin32.safetensors
#   python3 studies/python/splice_module.py init.safetensors builtin32.safetensors mn. \
#       training/gen4/medium-mn-init.safetensors
#   training/gen4/medium-mn.sh new | resume
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${FCL_BIN:-target/release/fcl-gpu}
# shellcheck source=../gen3/schedule.sh
. training/gen3/schedule.sh
# shellcheck source=kinds.sh
. training/gen4/kinds.sh
DATA=../shared/data/train,../shared/data/train-extra
OUT=training/gen4/medium-mn.safetensors
CKPT=training/gen4/medium-mn.ckpt.safetensors
case "${1:-resume}" in
  new)
    exec nice -n 5 "$BIN" train --init training/gen4/medium-mn-init.safetensors --freeze noise \
      --data "$DATA" --epochs 0,4,60 --samples "$GEN3_SAMPLES" --batch "$GEN3_BATCH" \
      --lr "$GEN3_LR" --halve-at "$GEN3_HALVE_AT" --val-max-faces "$GEN3_VAL_MAX_FACES" \
      --seed "$GEN3_SEED" --per-epoch 460 --out "$OUT" --levels "$NEXT_LEVELS,$SCAN_LEVELS" \
      ${TIME_LIMIT:+--time-limit "$TIME_LIMIT"}
    ;;
  resume)
    exec nice -n 5 "$BIN" train --resume "$CKPT" --data "$DATA" --out "$OUT" \
      --val-max-faces "$GEN3_VAL_MAX_FACES" --force ${TIME_LIMIT:+--time-limit "$TIME_LIMIT"}
    ;;
  *) echo "usage: medium-mn.sh new|resume" >&2; exit 2 ;;
esac
