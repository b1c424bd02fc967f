"""The layered module graph of trajtrack, and the check that every import runs downward.

    python docs/figures/architecture.py           # check, then draw docs/figures/architecture.png
    python docs/figures/architecture.py --check   # check only; exit status 1 on an upward import

Every import of a trajtrack module is read from the source with ``ast`` (module level and
inside functions, plus ``importlib.import_module("...")`` with a literal name, the way the
controller registry loads its classes). The modules are listed below in one order, bottom
layer first; an import is *upward* when it names a module later in the order (the same
layer included), and each one is printed. A module missing from the order is printed too.
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "src" / "trajtrack"
OUT = Path(__file__).resolve().with_name("architecture.png")

LAYERS = ["the problem", "measuring, services", "controllers", "running", "what users touch"]
# (layer, modules from left to right) per row of the picture, bottom row first; None leaves
# a gap. An import may go to any lower row, or to the right within its row: the order
# below (each row read right to left, bottom row first) is the one the check uses.
ROWS: list[tuple[int, list[str | None]]] = [
    (0, ["fileio", "references", "weights", "shapes", "shapes.box", "shapes.disc", "shapes.side", "shapes.shape", "validation",
         "records", "errors"]),
    (0, ["problem", "scenario", "plants.spec", "plants.mujoco", "plants.kinematic", "dynamics", "plants.params"]),
    (1, ["scenarios", "bound", "metrics", "plants", "progress", "interrupts", "cluster", "statistics", "artefacts"]),
    (2, ["controllers.value_kernel", "controllers.compiled", "controllers.base", "controllers.settings",
         "controllers.risk", "controllers.route"]),
    (2, ["controllers.gpi.settings", "controllers.gpi.distributed", "controllers.gpi.lookahead", "controllers.gpi.kernels",
         "controllers.gpi.model", "controllers.gpi.windows", "controllers.gpi.grid"]),
    (2, ["controllers.gpi", "controllers.gpi.dense", "controllers.gpi.policy", "controllers.gpi.solve",
         "controllers.gpi.memory", "controllers.gpi.cache", "controllers.gpi.stats"]),
    (2, ["controllers.terminal", "controllers.cec_nlp", "controllers.cec_layout", "controllers.cec_settings"]),
    (2, ["controllers.cec", "controllers.cec_problem", "controllers.cec_design", "controllers.cec_guard"]),
    (2, ["controllers", "controllers.options", "controllers.registry", "controllers.simple", "controllers.hybrid",
         "controllers.value_tail"]),
    (3, [None, "distributed", "simulate", None, None, None]),
    (4, ["plots", "plots.animation", "plots.sweep", "plots.runs", "plots.scene", "plots.style"]),
    (4, ["cli", "cli_parser", "cli_flags", "cli_bench", "cli_maps", "cli_commands", "tuning", "envs", "bench",
         "leaderboard", "experiments", "config", "report", "report_html", "viewer", "study", "trajtrack"]),
]
ORDER = [m for _, row in ROWS for m in reversed(row) if m is not None]

# The walk of docs/architecture.md: `trajtrack run` to metrics.json (edges importer -> imported).
RUN_PATH = [("cli", "cli_parser"), ("cli_parser", "cli_commands"), ("cli_commands", "experiments"), ("experiments", "config"), ("config", "fileio"), ("config", "scenario"),
            ("config", "controllers"), ("config", "controllers.settings"), ("experiments", "controllers"),
            ("controllers", "controllers.registry"), ("controllers.registry", "controllers.simple"),
            ("controllers.registry", "controllers.cec"), ("controllers.registry", "controllers.gpi"),
            ("experiments", "simulate"), ("simulate", "controllers.base"), ("simulate", "plants"),
            ("plants", "plants.spec"), ("plants.spec", "plants.kinematic"), ("plants.kinematic", "dynamics"),
            ("simulate", "metrics"), ("metrics", "problem"), ("metrics", "dynamics"),
            ("experiments", "report"), ("report", "fileio"), ("report", "plots"), ("plots", "problem")]
STEPS = {"cli": 1, "cli_parser": 1, "cli_commands": 1, "config": 2, "experiments": 3, "controllers": 4, "controllers.registry": 4,
         "controllers.settings": 4, "simulate": 5, "controllers.base": 5, "plants": 6, "plants.spec": 6, "dynamics": 6, "metrics": 7,
         "problem": 7, "report": 8, "fileio": 8, "plots": 8}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def short(full: str) -> str:
    return full.removeprefix("trajtrack.") if full != "trajtrack" else "trajtrack"


def imports(path: Path, modules: set[str]) -> set[tuple[str, bool]]:
    """(imported trajtrack module, lazy: imported by name at run time) for one file."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[tuple[str, bool]] = set()

    def resolve(level: int, module: str | None) -> str:
        if level == 0:
            return module or ""
        base = package.split(".")
        base = base[:len(base) - (level - 1)]
        return ".".join(base + ([module] if module else []))

    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {(a.name, False) for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            target = resolve(node.level, node.module)
            for a in node.names:  # `from . import plots` imports a module, `from .x import f` a name
                sub = f"{target}.{a.name}"
                found.add((sub if sub in modules else target, False))
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr == "import_module"):
            lit = [a.value for a in node.args if isinstance(a, ast.Constant) and isinstance(a.value, str)]
            if lit:
                found.add((resolve(len(lit[0]) - len(lit[0].lstrip(".")), lit[0].lstrip(".")), True))
            else:  # importlib.import_module(table[name], ...): the registry's and the lazy exports
                found |= _registry_targets(path, package)
    return {(m, lazy) for m, lazy in found if m in modules and m != name}


def _registry_targets(path: Path, package: str) -> set[tuple[str, bool]]:
    """The modules named by ".module:Class" or ".module" string constants in ``path``."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.startswith("."):
            out.add((f"{package}.{node.value.lstrip('.').split(':')[0]}", True))
    return out


def graph() -> dict[str, set[tuple[str, bool]]]:
    files = sorted(PACKAGE.rglob("*.py"))
    modules = {module_name(f) for f in files}
    return {short(module_name(f)): {(short(m), lazy) for m, lazy in imports(f, modules)} for f in files}


def check(edges: dict[str, set[tuple[str, bool]]]) -> list[str]:
    rank = {m: i for i, m in enumerate(ORDER)}
    problems = [f"{m}: not placed in a layer" for m in sorted(edges) if m not in rank]
    problems += [f"{m}: listed but not found" for m in ORDER if m not in edges]
    for src in sorted(edges, key=lambda m: rank.get(m, -1)):
        for dst, lazy in sorted(edges[src]):
            if src in rank and dst in rank and rank[dst] >= rank[src]:
                problems.append(f"upward import: {src} -> {dst}" + (" (by name)" if lazy else ""))
    return problems


def draw(edges: dict[str, set[tuple[str, bool]]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch

    width = 15.0
    ys, y = [], 0.0
    for i, (layer, _) in enumerate(ROWS):
        if i:
            y += 1.55 if layer != ROWS[i - 1][0] else 1.05
        ys.append(y)
    pos: dict[str, tuple[float, float]] = {}
    for (_, row), y in zip(ROWS, ys):
        for i, m in enumerate(row):
            if m is not None:
                pos[m] = (width / len(row) * (i + 0.5), y)

    path = set(RUN_PATH)
    on_path = {m for e in RUN_PATH for m in e}
    top = ys[-1]
    fig, ax = plt.subplots(figsize=(16, 10.5))
    ax.set_xlim(-2.0, width + 0.1)
    ax.set_ylim(-0.8, top + 1.15)
    ax.axis("off")

    shades = ["#eef3f8", "#f4f1e8", "#eef6ee", "#f6eef2", "#f0eef6"]
    for layer, title in enumerate(LAYERS):
        ly = [y for y, (l, _) in zip(ys, ROWS) if l == layer]
        lo, hi = min(ly) - 0.5, max(ly) + 0.5
        ax.add_patch(FancyBboxPatch((-1.95, lo), width + 2.0, hi - lo, boxstyle="round,pad=0,rounding_size=0.15",
                                    fc=shades[layer], ec="#c8c8c8", lw=0.8, zorder=0))
        ax.text(-1.85, (lo + hi) / 2, f"{layer + 1}  " + title.replace(", ", ",\n    "), ha="left", va="center",
                fontsize=10.5, color="#555555", fontweight="bold")

    for src, targets in edges.items():
        for dst, lazy in targets:
            if src not in pos or dst not in pos:
                continue
            (x0, y0), (x1, y1) = pos[src], pos[dst]
            hot = (src, dst) in path
            if y0 == y1:   # same row: an arc above the boxes, rightward
                start, end = (x0 + 0.1, y0 + 0.2), (x1 - 0.1, y1 + 0.2)
                style = f"arc3,rad={-min(0.3, 0.9 / abs(x1 - x0)):.3f}"   # about 0.4 high
            else:
                start, end, style = (x0, y0 - 0.22), (x1, y1 + 0.22), "arc3,rad=0.0"
            ax.annotate("", xy=end, xytext=start,
                        arrowprops=dict(arrowstyle="-|>", lw=2.4 if hot else 0.6, mutation_scale=13 if hot else 6,
                                        color="#d9480f" if hot else "#8c99a6", alpha=0.95 if hot else 0.3,
                                        linestyle="--" if lazy else "-", shrinkA=0, shrinkB=0,
                                        connectionstyle=style),
                        zorder=3 if hot else 1)

    names = {"controllers": "controllers/\n__init__", "controllers.gpi": "gpi/__init__", "trajtrack": "trajtrack/\n__init__"}
    for m, (x, y) in pos.items():
        label = names.get(m, m.replace("controllers.gpi.", "gpi/").replace("controllers.", "controllers/"))
        hot = m in on_path
        ax.text(x, y, label, ha="center", va="center", fontsize=10, zorder=4,
                fontweight="bold" if hot else "normal", color="#1b1b1b",
                bbox=dict(boxstyle="round,pad=0.3", fc="#ffe8d6" if hot else "white",
                          ec="#d9480f" if hot else "#8a8a8a", lw=1.6 if hot else 0.8))
        if m in STEPS:
            ax.text(x - 0.05 - 0.075 * len(label.split("\n")[0]), y + 0.3, str(STEPS[m]), ha="center", va="center",
                    fontsize=8.5, color="white", fontweight="bold", zorder=5,
                    bbox=dict(boxstyle="circle,pad=0.22", fc="#d9480f", ec="none"))

    ax.text(width / 2 - 1, top + 0.9, "trajtrack's modules by layer: every import points down a row, "
            "or rightward within a row", ha="center", va="center", fontsize=13.5)
    ax.text(width / 2 - 1, -0.68, "orange: the walk of `trajtrack run` to metrics.json (numbers: its steps in "
            "docs/architecture.md); dashed: imported by name on first use (the registry)",
            ha="center", va="center", fontsize=10, color="#444444")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="check the import direction only")
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    edges = graph()
    problems = check(edges)
    n = sum(len(t) for t in edges.values())
    print(f"{len(edges)} modules, {n} imports between them, {len(problems)} problems")
    for line in problems:
        print("  " + line)
    if not args.check:
        draw(edges, args.out)
        print(f"wrote {args.out}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
