"""Points/s of the exported graph in onnxruntime vs the torch model in eager mode, side by side.

    python bench/bench_export.py [--model ngif_serve/models/default.onnx --checkpoint CKPT] [--threads 2]

Measures, for the same points and pose, on the same threads: the SDF path (what a grid query runs:
the server's SDF-only cut of the graph vs `NeuralGIF.sdf`) and the full path with normals (what
mesh vertices run), and prints the ratios. A GEMM yardstick makes machines comparable.
"""

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import torch
from yardstick import measure_yardstick

from ngif_export.onnx_export import export_graph
from ngif_serve.engine.graph_cut import prune_to_outputs
from ngif_train.model.checkpoint import load_checkpoint

CHUNK = 65_536


def best_seconds(fn, repeats: int) -> float:
    """Fastest of `repeats` timed calls after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument(
        "--checkpoint", type=Path, default=Path("models/default/model.pt"), help="trained checkpoint"
    )
    p.add_argument("--threads", type=int, default=2, help="threads for both runtimes (default 2)")
    p.add_argument("--repeats", type=int, default=5, help="timed repeats, best kept (default 5)")
    args = p.parse_args()
    ck = load_checkpoint(args.checkpoint)
    model = ck.model.float().eval()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "model.onnx"
        export_graph(ck, args.checkpoint, path)
        full = onnx.load(str(path))
    options = ort.SessionOptions()
    options.intra_op_num_threads = args.threads
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    sessions = {
        "sdf": ort.InferenceSession(prune_to_outputs(full, ["sdf"]).SerializeToString(), options,
                                    providers=["CPUExecutionProvider"]),
        "full": ort.InferenceSession(full.SerializeToString(), options, providers=["CPUExecutionProvider"]),
    }  # fmt: skip
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    points = rng.uniform([-0.9, -1.3, -0.4], [0.9, 0.5, 0.4], (CHUNK, 3)).astype(np.float32)
    pose = (rng.normal(0, 0.3, 72)).astype(np.float32)
    feeds = {"points": points, "pose": pose, "betas": np.asarray(ck.info.betas, np.float32),
             "transl": np.zeros(3, np.float32)}  # fmt: skip
    tensors = [torch.as_tensor(v) for v in feeds.values()]
    print(measure_yardstick())
    versions = f"onnxruntime {ort.__version__}, torch {torch.__version__}"
    print(f"{CHUNK} points per call, best of {args.repeats}; {versions}")
    print(f"{'path':<22}{'onnxruntime pts/s':>20}{'torch eager pts/s':>20}{'ratio':>8}")
    with torch.inference_mode():
        for name, torch_fn in (("sdf (grid query)", lambda: model.sdf(*tensors)),
                               ("sdf + normals", lambda: model.sdf_and_normals(*tensors))):  # fmt: skip
            sess = sessions["sdf" if name.startswith("sdf (") else "full"]
            t_ort = best_seconds(lambda s=sess: s.run(None, feeds), args.repeats)
            t_torch = best_seconds(torch_fn, args.repeats)
            print(f"{name:<22}{CHUNK / t_ort:>20,.0f}{CHUNK / t_torch:>20,.0f}{t_torch / t_ort:>7.2f}x")


if __name__ == "__main__":
    main()
