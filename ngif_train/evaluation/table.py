"""Markdown tables of per-frame mesh metrics: one row per group (e.g. motion) and an overall row."""

from collections.abc import Sequence

from ngif_train.evaluation.metrics import MeshMetrics

_COLUMNS = (  # (header, field, decimals)
    ("P2S (mm)", "p2s_mm", 2),
    ("S2P (mm)", "s2p_mm", 2),
    ("Chamfer (mm)", "chamfer_mm", 2),
    ("IoU", "iou", 3),
    ("F-score (%)", "fscore", 2),
    ("Ghost (%)", "ghost_pct", 2),
    ("Ghost parts", "ghost_components", 2),
)


def metrics_table(frames: Sequence[tuple[str, MeshMetrics]], *, group_header: str = "motion") -> str:
    """Markdown table of `frames` ((group, metrics) pairs): each group's mean over its frames, in
    first-seen order, then "**all**", the mean over every frame (so larger groups weigh more)."""
    if not frames:
        raise ValueError("no frames to tabulate")
    groups: dict[str, list[MeshMetrics]] = {}
    for group, metrics in frames:
        groups.setdefault(group, []).append(metrics)
    rows = [*groups.items(), ("**all**", [m for _, m in frames])]
    lines = [
        "| " + " | ".join([group_header, "frames", *(h for h, _, _ in _COLUMNS)]) + " |",
        "|---|" + "---:|" * (1 + len(_COLUMNS)),
    ]
    for name, items in rows:
        mean = MeshMetrics.mean(items)
        cells = [f"{getattr(mean, field):.{digits}f}" for _, field, digits in _COLUMNS]
        lines.append("| " + " | ".join([name, str(len(items)), *cells]) + " |")
    return "\n".join(lines) + "\n"
