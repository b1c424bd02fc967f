"""Draw docs/figures/seams.png: the three places a user plugs in (an obstacle shape, a
plant, a controller) and what reads each of them.

    python docs/figures/seams.py
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch  # noqa: E402

OUT = Path(__file__).resolve().with_name("seams.png")

SEAMS = [  # (x, y, title, what it gives, how it joins)
    (0.02, 0.50, "Shape", "distance · clearance (CasADi)\noutline → segment distance, risk\nbounds, drawing, MuJoCo geom",
     "@register_shape\n[[obstacles]] kind = \"...\""),
    (0.35, 0.50, "PlantSpec", "planning model (euler | exact)\nbuild(scenario) → plant\nreset(x0), step(u, w)",
     "register_plant(name, spec)\n[plant] kind = \"...\""),
    (0.68, 0.50, "Controller", "__call__(t, state) → (v, ω)\nsettings_type (options, docs)\ntuning_space, report()",
     "register(name, cls)\nentry point · module:Class\npath/to/file.py:Class"),
]
READERS = [  # (x, y, title, text)
    (0.02, 0.05, "controllers", "CEC's rows, GPI's penalty and\nlookahead risk, the route's grid\nand gaps, the hybrid"),
    (0.35, 0.05, "simulate · metrics", "the closed loop, collisions,\npath safety, step risk,\nmin clearance"),
    (0.68, 0.05, "study · report · cli", "statistics, figures, report.md,\ntrajtrack options NAME,\ntuning"),
]


def box(ax, x, y, w, h, title, body, colour):
    ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.01", fc=colour, ec="0.3", lw=1.2))
    ax.text(x + w / 2, y + h - 0.035, title, ha="center", va="top", fontsize=12, weight="bold")
    ax.text(x + w / 2, y + h - 0.09, body, ha="center", va="top", fontsize=8.5, linespacing=1.35)


def main() -> None:
    fig, ax = plt.subplots(figsize=(10, 6), dpi=150)
    ax.set_axis_off()
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    for x, y, title, gives, joins in SEAMS:
        box(ax, x, y, 0.30, 0.42, title, gives + "\n\n" + joins, "#dbe9f6")
    for x, y, title, text in READERS:
        box(ax, x, y, 0.30, 0.24, title, text, "#f2f2f2")
    arrows = [(0, 0), (0, 1), (1, 1), (2, 1), (2, 2), (0, 2)]
    for i, j in arrows:
        start = (SEAMS[i][0] + 0.15, SEAMS[i][1])
        end = (READERS[j][0] + 0.15, READERS[j][1] + 0.24)
        ax.add_patch(FancyArrowPatch(start, end, arrowstyle="-|>", mutation_scale=12, color="0.35", lw=1.0))
    ax.set_title("Where trajtrack takes your own parts: one class each, registered where it is defined",
                 fontsize=11)
    fig.savefig(OUT, bbox_inches="tight")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
