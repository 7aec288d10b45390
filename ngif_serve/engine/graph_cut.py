"""Prune an ONNX graph to the nodes that some outputs need (e.g. the SDF without the normal network)."""

from __future__ import annotations

import onnx


def _used_names(node: onnx.NodeProto) -> set[str]:
    """Inputs of ``node``, including outer-scope names read inside its subgraphs (If, Loop, Scan)."""
    names = {name for name in node.input if name}
    for attr in node.attribute:
        graphs = [attr.g] if attr.type == onnx.AttributeProto.GRAPH else list(attr.graphs)
        for graph in graphs:
            for inner in graph.node:
                names |= _used_names(inner)
    return names


def prune_to_outputs(model: onnx.ModelProto, outputs: list[str]) -> onnx.ModelProto:
    """A copy of ``model`` whose graph computes only ``outputs``; unused inputs are dropped."""
    graph = model.graph
    known = {o.name: o for o in graph.output}
    missing = [name for name in outputs if name not in known]
    if missing:
        raise ValueError(f"graph has no output(s) {missing}")
    needed = set(outputs)
    kept: list[onnx.NodeProto] = []
    for node in reversed(graph.node):
        if needed.intersection(node.output):
            kept.append(node)
            needed |= _used_names(node)
    pruned = onnx.ModelProto()
    pruned.CopyFrom(model)
    g = pruned.graph
    del g.node[:], g.initializer[:], g.input[:], g.output[:], g.value_info[:]
    g.node.extend(reversed(kept))
    g.initializer.extend(t for t in graph.initializer if t.name in needed)
    g.input.extend(i for i in graph.input if i.name in needed)
    g.output.extend(known[name] for name in outputs)
    g.value_info.extend(v for v in graph.value_info if v.name in needed)
    return pruned
