"""ngif_export: turns a trained checkpoint into one ONNX graph (folder export/, import name ngif_export)."""
