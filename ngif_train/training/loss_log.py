"""The loss log of a run: `loss.csv` (one row every `log_every` steps) and its plot `loss.png`."""

import csv
import io
from pathlib import Path

from ngif_serve.engine.atomic import atomic_path, atomic_write_text
from ngif_train.training.config import LossWeights

TERMS = tuple(LossWeights.__dataclass_fields__)
COLUMNS = ("step", "stage", "loss", *TERMS, "lr", "seconds")


class LossLog:
    """Appends rows to RUN/loss.csv; on resume keeps only the rows up to the checkpoint's step
    (a kill may have left later rows, or half a row)."""

    def __init__(self, run_dir: Path, resume_step: int) -> None:
        self.csv_path = run_dir / "loss.csv"
        self.png_path = run_dir / "loss.png"
        rows = self.read() if resume_step else []
        kept = [r for r in rows if int(r["step"]) <= resume_step]
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, COLUMNS)
        writer.writeheader()
        writer.writerows(kept)
        atomic_write_text(self.csv_path, buffer.getvalue())

    def append(self, row: dict[str, float | int | str]) -> None:
        with open(self.csv_path, "a", newline="") as f:
            csv.DictWriter(f, COLUMNS).writerow({k: row.get(k, "") for k in COLUMNS})

    def read(self) -> list[dict[str, str]]:
        """Complete, well-formed rows of the CSV (none if it does not exist)."""
        if not self.csv_path.is_file():
            return []
        with open(self.csv_path, newline="") as f:
            rows = list(csv.DictReader(f))
        return [r for r in rows if None not in r.values() and r.get("seconds") and r["step"].isdigit()]

    def plot(self) -> None:
        """Write loss.png: each term and the total against the step (log scale), stages shaded."""
        from matplotlib.figure import Figure

        rows = self.read()
        fig = Figure(figsize=(10, 5), dpi=100)
        ax = fig.add_subplot()
        steps = [int(r["step"]) for r in rows]
        for key in ("loss", *TERMS):
            pts = [(s, float(r[key])) for s, r in zip(steps, rows, strict=True) if r[key] not in ("", "0.0")]
            if pts and any(v > 0 for _, v in pts):
                ax.plot(*zip(*pts, strict=True), label=key, lw=1.6 if key == "loss" else 1.0)
        stage_starts: dict[str, int] = {}
        for s, r in zip(steps, rows, strict=True):
            stage_starts.setdefault(r["stage"], s)
        for name, start in stage_starts.items():
            ax.axvline(start, color="0.6", lw=0.8, ls="--")
            ax.text(
                start, 1.0, f" {name}", transform=ax.get_xaxis_transform(), va="top", fontsize=8, color="0.3"
            )
        ax.set_yscale("log")
        ax.set_xlabel("step")
        ax.set_ylabel("loss (unweighted terms)")
        ax.grid(True, which="both", alpha=0.3)
        if rows:
            ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        fig.subplots_adjust(left=0.08, right=0.84)
        with atomic_path(self.png_path) as tmp:
            fig.savefig(tmp, format="png")
