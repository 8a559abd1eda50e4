"""Figures of the perception evaluation: confusion matrices and estimated-against-true range."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from perception.evaluate import WIDTH_BINS, bin_label


def plot_confusion(matrix: list[list[int]], labels: list[str], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = np.asarray(matrix)
    fig, ax = plt.subplots(figsize=(4, 3.6), constrained_layout=True)
    ax.imshow(m, cmap="Blues")
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            ax.text(j, i, str(m[i, j]), ha="center", va="center", color="k" if m[i, j] < m.max() / 2 else "w")
    ax.set_xticks(range(len(labels)), labels)
    ax.set_yticks(range(len(labels)), labels)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_confusion_grid(slices: dict[str, list[list[int]]], path: Path, prefix: str) -> None:
    """One small confusion matrix per slice whose name starts with ``prefix`` (e.g. "model=")."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    items = [(k, np.asarray(v)) for k, v in slices.items() if k.startswith(prefix)]
    if not items:
        return
    fig, axes = plt.subplots(1, len(items), figsize=(3.0 * len(items), 3.2), constrained_layout=True, squeeze=False)
    for ax, (name, m) in zip(axes[0], items, strict=True):
        ax.imshow(m, cmap="Blues")
        for i in range(2):
            for j in range(2):
                ax.text(j, i, str(m[i, j]), ha="center", va="center", color="k" if m[i, j] < m.max() / 2 else "w")
        acc = np.trace(m) / max(1, m.sum())
        ax.set_title(f"{name.split('=', 1)[1]}: {acc:.3f}")
        ax.set_xticks([0, 1], ["unl.", "loaded"])
        ax.set_yticks([0, 1], ["unl.", "loaded"])
        ax.set_xlabel("predicted")
    axes[0][0].set_ylabel("true")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_distance(true: np.ndarray, preds: dict[str, np.ndarray], width: np.ndarray, path: Path) -> None:
    """Estimated vs true (scatter) and relative error vs box width, for each method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True)
    for name, p_ in preds.items():
        axes[0].scatter(true, p_, s=4, alpha=0.4, label=name)
    lim = [0, float(true.max()) * 1.05]
    axes[0].plot(lim, lim, "k--", lw=1)
    axes[0].set_xlim(lim)
    axes[0].set_ylim(lim)
    axes[0].set_xlabel("true distance (m)")
    axes[0].set_ylabel("estimated distance (m)")
    axes[0].legend(markerscale=4)
    centres = []
    for k in range(len(WIDTH_BINS) - 1):
        m = (width >= WIDTH_BINS[k]) & (width < WIDTH_BINS[k + 1])
        centres.append((k, m))
    for name, p_ in preds.items():
        rel = (p_ - true) / true
        vals = [float(np.sqrt(np.mean(rel[m] ** 2))) if m.any() else np.nan for _, m in centres]
        axes[1].plot(range(len(vals)), vals, "o-", label=name)
    axes[1].set_xticks(range(len(centres)), [bin_label(WIDTH_BINS, k, "") for k, _ in centres], rotation=30)
    axes[1].set_xlabel("box width (px)")
    axes[1].set_ylabel("relative RMSE")
    axes[1].set_yscale("log")
    axes[1].axhline(0.05, color="tab:green", ls=":", label="5 %")
    axes[1].axhline(0.10, color="tab:orange", ls=":", label="10 %")
    axes[1].legend()
    fig.savefig(path, dpi=110)
    plt.close(fig)
