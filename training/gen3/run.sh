#!/usr/bin/env bash
# Generation 3's training run (issue: accuracy generation 3). Start it once with `new`; every
# later stretch resumes from the committed checkpoint with `resume` (bit-exact).
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${FCL_BIN:-target/release/fcl-gpu}
OUT=training/gen3/fcl-medium-gen3.safetensors
CKPT=training/gen3/fcl-medium-gen3.ckpt.safetensors
case "${1:-resume}" in
  new)
    exec nice -n 19 "$BIN" train --data ../shared/data/train --config medium \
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
esac
