#!/usr/bin/env bash
# Generation 4's fine-tunes on the kinds real scans measure like (issue 42), both the way the
# shipped model was made (its joint stage alone, FT_* of training/gen3/schedule.sh: 12
# epochs at 0.0003 halved at 8, seed 5), on the 169 training meshes (train + train-extra,
# 460 copies drawn per epoch from the grid, as the ablation) and generation 3's kinds plus
# the noise real depth scans measure like (docs/evaluation.md, "Measuring a scanner's
# noise"): wide correlated fields (5–20 ē, up to 0.9 ē) and the per-vertex + wide mix along
# the viewing axis. Two starting points (FROM):
#   builtin (ft-kinds.*): the shipped model, M_g alone (--freeze noise,classifier: the noise
#     estimator that --passes auto and --relax auto read stays as shipped);
#   169 (ft169-kinds.*): the data ablation's arm 169, every sub-network trained (its noise
#     estimator is its own, read by the auto rules through a calibration fitted afterwards:
#     studies/src/noise_calibration.rs);
#   graft169 (ft169g-kinds.*): ft169-kinds with the built-in noise estimator grafted back
#     (`fcl-gpu model graft training/gen4/ft169-kinds.safetensors --from builtin --module
#     noise -o training/gen4/ft169-kinds-mn.safetensors`) and kept (--freeze noise), so the
#     auto rules read the scale they were fitted on, without a calibration; the rest learns
#     to read that estimator.
#   [FROM=builtin|169|graft169] training/gen4/finetune-kinds.sh new | resume
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${FCL_BIN:-target/release/fcl-gpu}
# shellcheck source=../gen3/schedule.sh
. training/gen3/schedule.sh
# shellcheck source=kinds.sh
. training/gen4/kinds.sh
DATA=../shared/data/train,../shared/data/train-extra
case "${FROM:-builtin}" in
  builtin) NAME=ft-kinds START=(--init builtin --freeze noise,classifier) ;;
  169) NAME=ft169-kinds START=(--init training/gen4/ablation-169.safetensors) ;;
  graft169) NAME=ft169g-kinds START=(--init training/gen4/ft169-kinds-mn.safetensors --freeze noise) ;;
  *) echo "FROM: builtin, 169 or graft169" >&2; exit 2 ;;
esac
OUT=training/gen4/$NAME.safetensors
CKPT=training/gen4/$NAME.ckpt.safetensors
case "${1:-resume}" in
  new)
    exec nice -n 5 "$BIN" train "${START[@]}" --data "$DATA" \
      --epochs "$FT_EPOCHS" --samples "$GEN3_SAMPLES" --batch "$GEN3_BATCH" --lr "$FT_LR" \
      --halve-at "$FT_HALVE_AT" --val-max-faces "$GEN3_VAL_MAX_FACES" --seed "$FT_SEED" \
      --per-epoch 460 --out "$OUT" --levels "$NEXT_LEVELS,$SCAN_LEVELS" ${TIME_LIMIT:+--time-limit "$TIME_LIMIT"}
    ;;
  resume)
    exec nice -n 5 "$BIN" train --resume "$CKPT" --data "$DATA" --out "$OUT" \
      --val-max-faces "$GEN3_VAL_MAX_FACES" --force ${TIME_LIMIT:+--time-limit "$TIME_LIMIT"}
    ;;
  *) echo "usage: [FROM=builtin|169|graft169] finetune-kinds.sh new|resume" >&2; exit 2 ;;
esac
