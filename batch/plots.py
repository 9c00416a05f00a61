"""An experiment's plots (PNG and SVG): success rate, planning time and cost per planner and map, and the anytime
planners' best cost over time."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from wheelplan.batch.experiment import Experiment  # noqa: E402
from wheelplan.batch.outputs import executions  # noqa: E402


def _save(fig, folder: str, name: str) -> None:
    fig.tight_layout()
    for ext in ("png", "svg"):
        fig.savefig(os.path.join(folder, f"{name}.{ext}"), dpi=120)
    plt.close(fig)


def save_plots(exp: Experiment, rows: list[dict], folder: str) -> None:
    os.makedirs(folder, exist_ok=True)
    configs = [p.name for p in exp.planners]
    for m in exp.maps:
        mine = [r for r in rows if r["map"] == m.label]
        if not mine:
            continue
        robots = [r for r in exp.robots if any(x["robot"] == r for x in mine)]
        panels = 4 if exp.execution is not None else 3
        fig, axes = plt.subplots(1, panels, figsize=(5 + (2.9 if panels == 4 else 2.2) * len(configs), 4.2))
        width = 0.8 / max(1, len(robots))
        for k, robot in enumerate(robots):
            xs = [i + (k - (len(robots) - 1) / 2) * width for i in range(len(configs))]
            rate = []
            for c in configs:
                runs = [r for r in mine if r["robot"] == robot and r["planner"] == c]
                rate.append(sum(r["solved"] for r in runs) / len(runs) if runs else 0.0)
            axes[0].bar(xs, rate, width=width, label=robot)
            if panels == 4:  # the share of the followed plans' runs that touched nothing
                share = [executions([r for r in mine if r["robot"] == robot and r["planner"] == c])["execution_share"]
                         for c in configs]
                axes[3].bar(xs, [0.0 if v is None else v for v in share], width=width, label=robot)
            for ax, field in ((axes[1], "time"), (axes[2], "cost")):
                data = [[r[field] for r in mine if r["robot"] == robot and r["planner"] == c
                         and r[field] is not None and (field == "time" or r["solved"])] or [float("nan")]
                        for c in configs]
                ax.boxplot(data, positions=xs, widths=width * 0.9, manage_ticks=False)
        titles = ("success rate", "planning time (s)", "cost of solved runs", "followed with noise: collision-free")
        for ax, title in zip(axes, titles):
            ax.set_xticks(range(len(configs)))
            ax.set_xticklabels(configs, rotation=30, ha="right", fontsize=8)
            ax.set_title(title, fontsize=9)
            ax.grid(True, axis="y", linewidth=0.3)
        axes[0].set_ylim(0, 1.05)
        if panels == 4:
            axes[3].set_ylim(0, 1.05)
        axes[0].legend(fontsize=7)
        fig.suptitle(f"{exp.name}: {m.label} ({len(m.problems)} problems x {exp.runs} seeds)", fontsize=10)
        _save(fig, folder, f"{m.label.replace('.', '_')}-planners")
        anytime = [r for r in mine if r.get("improvements")]
        if anytime:
            fig, ax = plt.subplots(figsize=(7, 4.2))
            colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
            keys = sorted({(r["robot"], r["planner"]) for r in anytime})
            for i, key in enumerate(keys):
                for j, r in enumerate(x for x in anytime if (x["robot"], x["planner"]) == key):
                    best = min(p["cost"] for p in r["improvements"])
                    ts = [p["time"] for p in r["improvements"]] + [r["time"]]
                    cs = [p["cost"] / best for p in r["improvements"]] + [r["improvements"][-1]["cost"] / best]
                    ax.step(ts, cs, where="post", color=colors[i % len(colors)], alpha=0.5, linewidth=1,
                            label=f"{key[0]}, {key[1]}" if j == 0 else None)
            ax.set_xscale("log")
            ax.set_xlabel("time (s)")
            ax.set_ylabel("cost / the run's final cost")
            ax.set_title(f"{exp.name}: {m.label}, the anytime planners' plans over time", fontsize=9)
            ax.grid(True, linewidth=0.3)
            ax.legend(fontsize=7)
            _save(fig, folder, f"{m.label.replace('.', '_')}-anytime")
