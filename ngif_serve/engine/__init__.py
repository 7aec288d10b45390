"""The engine: an exported graph from file to mesh to GLB (runtime, grid, extraction, meshing, motions).

It knows nothing of HTTP: ``ngif_serve.api``, the CLIs, ``ngif-eval`` and ``ngif_ray`` build on it.
"""
