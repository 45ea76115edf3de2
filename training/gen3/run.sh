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
case "${1:-resume}" in
  new)
    exec nice -n 19 "$BIN" train --data ../shared/data/train --config "$CONFIG" \
      --epochs 6,4,60 --samples 160 --batch 64 --lr 0.001 --halve-at 4,30,45,55 \
      --val-max-faces 20000 --seed 3 --out "$OUT" \
      --levels normal:0.1,normal:0.2,normal:0.3,normal:0.5,normal:0.7,iso:0.2,iso:0.3,iso:0.4,imp:0.1,imp:0.3,imp:0.6,normal:0.2+imp:0.2,iso:0.2+imp:0.1,corr:0.3,corr:0.5@5,view:0.4,depth:0.2,depth:0.4,depth:0.3+normal:0.1
    ;;
  resume)
    # --val-max-faces is not in the checkpoint (validation does not change the weights):
    # give the run's value again so the CSV's validation column stays comparable.
    exec nice -n 19 "$BIN" train --resume "$CKPT" --data ../shared/data/train --out "$OUT" \
      --val-max-faces 20000 --force
    ;;
  *) echo "usage: run.sh new|resume [small|medium|paper]" >&2; exit 2 ;;
esac
