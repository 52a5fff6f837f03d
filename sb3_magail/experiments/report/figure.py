"""The report's figure (the paper's Figure 2: normalized score against the number of demonstrations)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sb3_magail.experiments import paper
from sb3_magail.experiments.report.results import METHOD_ORDER, Results, method_label, method_rank


def figure(results: Results, path: Path) -> bool:
    """Figure 2: normalized score against demonstrations, a line per method, error bars over seeds (std), the
    paper's values dashed. One panel per (expert protocol, cooperative task). Returns whether it was drawn."""
    panels = sorted({(k[1], k[0]) for k in results.keys(competitive=False)})
    if not panels:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    experts = sorted({e for e, _ in panels})
    tasks = sorted({t for _, t in panels})
    fig, axes = plt.subplots(len(experts), len(tasks), figsize=(5 * len(tasks), 3.6 * len(experts)), squeeze=False)
    colors = {m: f"C{i}" for i, m in enumerate(METHOD_ORDER)}
    for r, expert in enumerate(experts):
        for c, task in enumerate(tasks):
            ax = axes[r][c]
            methods = sorted({k[3] for k in results.train if k[0] == task and k[1] == expert}, key=method_rank)
            for method in methods:
                xs, ys, es = [], [], []
                for key in sorted(k for k in results.train if k[:2] == (task, expert) and k[3] == method):
                    norms = [n for _, n in results.per_seed(key).values() if n is not None]
                    if norms:
                        xs.append(key[2])
                        ys.append(np.mean(norms))
                        es.append(np.std(norms, ddof=1) if len(norms) > 1 else 0.0)
                if xs:
                    ax.errorbar(
                        xs, ys, yerr=es, marker="o", capsize=3, color=colors.get(method), label=method_label(method)
                    )
                ref = paper.NORMALIZED.get(task, {}).get(method)
                if ref:
                    px = sorted(ref)
                    ax.plot(px, [ref[x] for x in px], "--", color=colors.get(method), alpha=0.6)
            ax.set_title(f"{task}, {expert} expert")
            ax.set_xlabel("demonstrations")
            ax.set_ylabel("normalized score")
            ax.grid(alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7, loc="lower right")
            else:  # the panel grid is every protocol by every task; this pair has no scored training cell yet
                ax.text(0.5, 0.5, "no scores yet", ha="center", va="center", transform=ax.transAxes)
    fig.suptitle("Figure 2: ours solid (mean +- std over seeds),\nthe paper dashed", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
