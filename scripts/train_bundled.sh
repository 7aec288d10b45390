#!/usr/bin/env bash
# Reproduce one bundled model from nothing: build its data, train, export, evaluate.
#   bash scripts/train_bundled.sh dress    # → models/default/model.pt, ngif_serve/models/default.onnx
#   bash scripts/train_bundled.sh tight    # → models/tight/model.pt,   ngif_serve/models/tight.onnx
#   bash scripts/train_bundled.sh shapes   # → models/shapes/model.pt,  ngif_serve/models/shapes.onnx
# (shapes: the multi-shape model, unclothed, on the shape set of `ngif-data build-shapes`.)
# Needs the training install (scripts/test.sh makes it). Data in data/SUBJECT, runs in runs/SUBJECT.
set -euo pipefail
cd "$(dirname "$0")/.."
subject=${1:?usage: train_bundled.sh dress|tight|shapes}
# name, and the coat (ngif-data --coat, mm) of the scans each bundled model was trained on
case "$subject" in
  dress) name=default coat=0 ;;
  tight) name=tight coat=1.5 ;;
  shapes) name=shapes coat=0 ;;
  *) echo "train_bundled.sh: error: unknown model '$subject' (dress, tight or shapes)" >&2; exit 2 ;;
esac
bin=.venv/bin
# (a rerun completes the data: the frames already there are kept, those of a grown library added)
if [ "$subject" = shapes ]; then
  "$bin/ngif-data" build-shapes --out data/shapes --garment none --coat "$coat"
else
  "$bin/ngif-data" build --out "data/$subject" --garment "$subject" --coat "$coat"
fi
config=()  # a model's train_config.json holds what it trains differently from the defaults
[ -f "models/$name/train_config.json" ] && config=(--config "models/$name/train_config.json")
"$bin/ngif-train" --data "data/$subject" --out "runs/$subject" --threads "${THREADS:-2}" --resume "${config[@]}"
mkdir -p "models/$name"
cp "runs/$subject/model.pt" "models/$name/model.pt"
"$bin/ngif-export" "models/$name/model.pt" "ngif_serve/models/$name.onnx"
if [ "$subject" = shapes ]; then
  .venv/bin/python scripts/eval_shapes.py data/shapes "models/$name/model.pt" runs/shapes-eval --every 4
else
  for part in test ood; do
    "$bin/ngif-eval" --data "data/$subject" --model "models/$name/model.pt" --part "$part" --every 2 \
      --out "runs/$subject-eval-$part"
  done
fi
