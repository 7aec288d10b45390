"""Cuts of an ONNX graph: pruned to the nodes some outputs need (e.g. the SDF without the normal
network), and split into the work of a pose and the work of each chunk of points."""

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


def _with_graph(
    model: onnx.ModelProto,
    nodes: list[onnx.NodeProto],
    inputs: list[onnx.ValueInfoProto],
    outputs: list[onnx.ValueInfoProto],
) -> onnx.ModelProto:
    """``model`` with these nodes, inputs and outputs, pruned to what the outputs need."""
    out = onnx.ModelProto()
    out.CopyFrom(model)
    g = out.graph
    del g.node[:], g.input[:], g.output[:], g.value_info[:]
    g.node.extend(nodes)
    g.input.extend(inputs)
    g.output.extend(outputs)
    return prune_to_outputs(out, [o.name for o in outputs])


def split_per_point(
    model: onnx.ModelProto, varying: str = "points"
) -> tuple[onnx.ModelProto, onnx.ModelProto]:
    """Split ``model`` into what does not depend on input ``varying`` and what does.

    The first graph (the *pose stage*) holds the nodes that read the other inputs (pose, betas,
    translation: forward kinematics, bone transforms) but not ``varying``; its outputs are the
    tensors of those nodes that the rest reads (none: a graph with no outputs). The second (the
    *point stage*) takes ``varying``, those tensors and the other inputs it reads itself, and
    computes ``model``'s outputs. Run once per pose and once per chunk of points, they give
    ``model``'s outputs without redoing the pose's work for every chunk. Nodes that read only
    constants go to whichever stage reads them (a runtime folds them there).
    """
    graph = model.graph
    inputs = {i.name: i for i in graph.input}
    if varying not in inputs:
        raise ValueError(f"graph has no input {varying!r}")
    per_point, per_pose = {varying}, set(inputs) - {varying}
    point_nodes: list[onnx.NodeProto] = []
    pose_nodes: list[onnx.NodeProto] = []
    for node in graph.node:
        used = _used_names(node)
        if used & per_point:
            point_nodes.append(node)
            per_point |= set(node.output)
        elif used & per_pose:
            pose_nodes.append(node)
            per_pose |= set(node.output)
        else:  # constants only: to both (pruning drops them where unused)
            point_nodes.append(node)
            pose_nodes.append(node)
    reads = set().union(*(_used_names(n) for n in point_nodes)) | {o.name for o in graph.output}
    known = _value_infos(model)
    staged = [
        known[name] for node in pose_nodes for name in node.output if name in reads and name in per_pose
    ]
    own = [value for name, value in inputs.items() if name == varying or name in reads]
    pose = _with_graph(model, pose_nodes, [v for n, v in inputs.items() if n != varying], staged)
    return pose, _with_graph(model, point_nodes, [*own, *staged], list(graph.output))


def _value_infos(model: onnx.ModelProto) -> dict[str, onnx.ValueInfoProto]:
    """Type and shape (as far as ONNX shape inference knows it) of every named tensor of ``model``:
    runtimes such as OpenVINO need the static sizes of a stage's inputs."""
    inferred = onnx.shape_inference.infer_shapes(model).graph
    return {v.name: v for v in [*inferred.input, *inferred.value_info, *inferred.output]}
