"""The bundled models, by the garment their subject wears: checkpoint and bundled export."""

from pathlib import Path

from ngif_serve.api.settings import default_model_path

REPO = Path(__file__).resolve().parents[1]
CHECKPOINTS = {
    "dress": REPO / "models" / "default" / "model.pt",
    "tight": REPO / "models" / "tight" / "model.pt",
}
EXPORTS = {"dress": default_model_path(), "tight": default_model_path().with_name("tight.onnx")}
