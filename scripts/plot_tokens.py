#!/usr/bin/env python3
"""Plots the token curve of `cargo bench -p zing3d-synth --bench tokens`.

    python3 scripts/plot_tokens.py target/tokens_curve.csv docs/img/tokens_curve.png

Input tokens per scene (x) against node precision and recall (y), one point per request setting,
the first requests (prompt v1, every frame) a red star, the Pareto front (fewest input tokens for
precision and recall together) in blue. Needs matplotlib.
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main() -> None:
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    rows = list(csv.DictReader(open(sys.argv[1], newline="")))
    if not rows:
        sys.exit("no rows in " + sys.argv[1])
    x = [float(r["input_tokens"]) / 1000 for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharex=True)
    for ax, key, name in ((axes[0], "precision", "node precision"), (axes[1], "recall", "recall")):
        y = [float(r[key]) for r in rows]
        for xi, yi, r in zip(x, y, rows):
            first = r["setting"].startswith("v1")
            ax.scatter(xi, yi, s=60 if first else 30, marker="*" if first else "o",
                       color="tab:red" if first else ("tab:blue" if r["front"] == "true" else "tab:gray"))
            ax.annotate(r["setting"].replace("v2 frames ", "").replace(" side ", "/"), (xi, yi),
                        fontsize=7, xytext=(3, 3), textcoords="offset points")
        base = y[0]
        ax.axhline(base - 0.01, color="tab:red", linestyle=":", linewidth=1, label="first requests - 1 point")
        ax.axvline(x[0] / 2, color="tab:green", linestyle=":", linewidth=1, label="half the input tokens")
        ax.set_xlabel("input tokens per scene (thousands; images by Gemini 2.x's rule, text)")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.suptitle("zing3d: VLM input tokens per scene against graph quality (synthetic bench, default noise; blue: Pareto front)")
    fig.tight_layout()
    fig.savefig(sys.argv[2], dpi=110)
    print("wrote", sys.argv[2])


if __name__ == "__main__":
    main()
