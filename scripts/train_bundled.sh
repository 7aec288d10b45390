#!/usr/bin/env bash
# Reproduce one bundled model from nothing: build its subject, train, export, evaluate.
#   bash scripts/train_bundled.sh dress   # → models/default/model.pt, ngif_serve/models/default.onnx
#   bash scripts/train_bundled.sh tight   # → models/tight/model.pt,   ngif_serve/models/tight.onnx
# Needs the training install (scripts/test.sh makes it). Data in data/GARMENT, runs in runs/GARMENT.
set -euo pipefail
cd "$(dirname "$0")/.."
garment=${1:?usage: train_bundled.sh dress|tight}
case "$garment" in
  dress) name=default ;;
  tight) name=tight ;;
  *) echo "train_bundled.sh: error: unknown garment '$garment' (dress or tight)" >&2; exit 2 ;;
esac
bin=.venv/bin
[ -d "data/$garment" ] || "$bin/ngif-data" build --out "data/$garment" --garment "$garment"
config=()  # a model's train_config.json holds what it trains differently from the defaults
[ -f "models/$name/train_config.json" ] && config=(--config "models/$name/train_config.json")
"$bin/ngif-train" --data "data/$garment" --out "runs/$garment" --threads "${THREADS:-2}" --resume "${config[@]}"
mkdir -p "models/$name"
cp "runs/$garment/model.pt" "models/$name/model.pt"
"$bin/ngif-export" "models/$name/model.pt" "ngif_serve/models/$name.onnx"
for part in test ood; do
  "$bin/ngif-eval" --data "data/$garment" --model "models/$name/model.pt" --part "$part" --every 2 \
    --out "runs/$garment-eval-$part"
done
