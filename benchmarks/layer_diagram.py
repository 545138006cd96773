"""Draw the package's layers (docs/figures/layers.png) from the import-linter contract in pyproject.toml.

Each box is a package, with its module count and lines of code; the layers
are read from ``[tool.importlinter]``, so the picture is the contract that
``tests/test_architecture.py`` enforces, not a drawing kept by hand.  The
arrows on the right are the package-level imports actually present
(``grimp``, the graph import-linter builds), drawn from importer to imported.

Run: python benchmarks/layer_diagram.py [--out docs/figures/layers.png]
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

import grimp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def layers() -> list[list[str]]:
    doc = tomllib.loads((ROOT / "pyproject.toml").read_text())
    contract = next(c for c in doc["tool"]["importlinter"]["contracts"] if c["type"] == "layers")
    return [[m.strip() for m in row.replace(":", "|").split("|")] for row in contract["layers"]]


def size(module: str) -> tuple[int, int]:
    """(modules, lines) of a package or a single module."""
    path = ROOT / Path(*module.split("."))
    files = sorted(path.rglob("*.py")) if path.is_dir() else [path.with_suffix(".py")]
    return len(files), sum(len(f.read_text().splitlines()) for f in files)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "figures" / "layers.png"))
    args = ap.parse_args(argv)
    rows = layers()
    graph = grimp.build_graph("uav_fdi", cache_dir=None)
    pos = {}
    fig, ax = plt.subplots(figsize=(12, 0.9 * len(rows) + 1))
    for depth, row in enumerate(rows):
        y = len(rows) - depth
        w = 10.0 / len(row)
        for k, m in enumerate(row):
            x = k * w
            n, loc = size(m)
            ax.add_patch(FancyBboxPatch((x + 0.08, y - 0.32), w - 0.16, 0.64, boxstyle="round,pad=0.02",
                                        fc="#e8f0fa" if len(row) > 1 else "#dbe9d6", ec="0.3"))
            ax.text(x + w / 2, y + 0.08, m.removeprefix("uav_fdi."), ha="center", va="center", fontsize=10,
                    weight="bold")
            ax.text(x + w / 2, y - 0.17, f"{n} modules, {loc} lines" if n > 1 else f"{loc} lines", ha="center",
                    va="center", fontsize=7.5, color="0.3")
            pos[m] = (x + w / 2, y)
    for a in pos:
        for b in pos:
            if a != b and pos[a][1] > pos[b][1] and graph.direct_import_exists(importer=a, imported=b,
                                                                              as_packages=True):
                if pos[a][1] - pos[b][1] == 1:
                    ax.add_patch(FancyArrowPatch((pos[a][0], pos[a][1] - 0.34), (pos[b][0], pos[b][1] + 0.34),
                                                 arrowstyle="-|>", mutation_scale=8, color="0.55", lw=0.6))
    ax.text(10.2, len(rows) + 0.2, "imports go down only\n(arrows: imports between\nadjacent layers)", fontsize=8,
            va="top", color="0.3")
    ax.set_xlim(-0.1, 12.0)
    ax.set_ylim(0.4, len(rows) + 0.6)
    ax.axis("off")
    ax.set_title("uav_fdi layers (pyproject.toml [tool.importlinter]; '|' = independent packages of one layer)")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
