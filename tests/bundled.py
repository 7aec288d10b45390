"""The bundled models, by the garment their subject wears: checkpoint and bundled export (``none``:
the multi-shape model, unclothed; its default body is its training shapes' mean)."""

from pathlib import Path

from ngif_serve.api.settings import default_model_path
from ngif_train.synth.scan import COAT

REPO = Path(__file__).resolve().parents[1]
CHECKPOINTS = {
    "dress": REPO / "models" / "default" / "model.pt",
    "tight": REPO / "models" / "tight" / "model.pt",
    "none": REPO / "models" / "shapes" / "model.pt",
}
EXPORTS = {
    "dress": default_model_path(),
    "tight": default_model_path().with_name("tight.onnx"),
    "none": default_model_path().with_name("shapes.onnx"),
}
# the coat (metres, ngif_train.synth.scan) of the scans each bundled model was trained on: the
# tests scan their truth the same way
COATS = {"dress": 0.0, "tight": COAT, "none": 0.0}
