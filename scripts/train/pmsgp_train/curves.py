"""The learning curve of a run as an SVG beside its log.csv: training and validation loss per
epoch on the left, validation Acc on the right, the best epoch and any learning-rate cut
marked. Plain SVG written by hand, so the pinned environment needs no plotting package and the
file diffs as text."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence
from xml.sax.saxutils import escape

WIDTH, HEIGHT = 720, 300
PANEL_W, PANEL_H = 300, 210
LEFT, TOP = 60, 40


def _values(history: Sequence[dict[str, Any]], key: str) -> list[tuple[int, float]]:
    out = []
    for row in history:
        try:
            v = float(row[key])
        except (KeyError, TypeError, ValueError):
            continue
        if math.isfinite(v):
            out.append((int(row["epoch"]), v))
    return out


def rate_text(lr: float) -> str:
    """A learning rate as log.csv's `lr` column holds it."""
    return f"{lr:.3g}"


def logged_rates(history: Sequence[dict[str, Any]], base_lr: float) -> list[str]:
    """Each epoch's learning rate as logged; a row from before the `lr` column ran at `base_lr`."""
    base = rate_text(base_lr)
    return [r.get("lr") or base for r in history]


def rate_changes(history: Sequence[dict[str, Any]], base_lr: float) -> list[int]:
    """The row indices of the learning-rate cuts (`--lr-cuts`): each row whose rate differs from
    the row before it, the first compared with `base_lr`."""
    rates = [rate_text(base_lr)] + logged_rates(history, base_lr)
    return [k for k in range(len(history)) if rates[k] != rates[k + 1]]


def lr_changes(history: Sequence[dict[str, Any]], base_lr: float) -> list[tuple[int, str]]:
    """(epoch, new rate) for each learning-rate cut."""
    rates = logged_rates(history, base_lr)
    return [(int(history[k]["epoch"]), rates[k]) for k in rate_changes(history, base_lr)]


def _panel(
    x0: float,
    title: str,
    series: list[tuple[str, str, list[tuple[int, float]]]],
    epochs: int,
    best: int | None,
    cuts: Sequence[tuple[int, str]] = (),
) -> str:
    """One plot at x offset `x0`: each series a (label, colour, points) polyline; the best epoch
    a dashed line, each learning-rate cut a dotted one labelled with the new rate."""
    values = [v for _, _, pts in series for _, v in pts]
    lo, hi = (min(values), max(values)) if values else (0.0, 1.0)
    if hi - lo < 1e-9:
        lo, hi = lo - 0.5, hi + 0.5
    span_e = max(epochs - 1, 1)

    def xy(e: int, v: float) -> tuple[float, float]:
        return x0 + (e - 1) / span_e * PANEL_W, TOP + (hi - v) / (hi - lo) * PANEL_H

    parts = [
        f'<rect x="{x0}" y="{TOP}" width="{PANEL_W}" height="{PANEL_H}" fill="none" stroke="#888"/>',
        f'<text x="{x0 + PANEL_W / 2}" y="{TOP - 12}" text-anchor="middle">{escape(title)}</text>',
        f'<text x="{x0 - 6}" y="{TOP + 4}" text-anchor="end">{hi:.4g}</text>',
        f'<text x="{x0 - 6}" y="{TOP + PANEL_H + 4}" text-anchor="end">{lo:.4g}</text>',
        f'<text x="{x0}" y="{TOP + PANEL_H + 18}" text-anchor="middle">1</text>',
        f'<text x="{x0 + PANEL_W}" y="{TOP + PANEL_H + 18}" text-anchor="middle">{epochs}</text>',
        f'<text x="{x0 + PANEL_W / 2}" y="{TOP + PANEL_H + 32}" text-anchor="middle">epoch</text>',
    ]
    if best is not None:
        bx, _ = xy(best, lo)
        parts.append(f'<line x1="{bx:.1f}" y1="{TOP}" x2="{bx:.1f}" y2="{TOP + PANEL_H}" stroke="#bbb" stroke-dasharray="4 3"/>')
    for e, lr in cuts:
        cx, _ = xy(e, lo)
        parts.append(f'<line x1="{cx:.1f}" y1="{TOP}" x2="{cx:.1f}" y2="{TOP + PANEL_H}" stroke="#555" stroke-dasharray="1 2"/>')
        parts.append(f'<text x="{cx + 3:.1f}" y="{TOP + PANEL_H - 6}" fill="#555">lr {escape(lr)}</text>')
    for k, (label, colour, pts) in enumerate(series):
        if pts:
            coords = " ".join(f"{x:.1f},{y:.1f}" for x, y in (xy(e, v) for e, v in pts))
            parts.append(f'<polyline points="{coords}" fill="none" stroke="{colour}" stroke-width="1.5"/>')
        parts.append(f'<text x="{x0 + 8}" y="{TOP + 16 + 14 * k}" fill="{colour}">{escape(label)}</text>')
    return "\n".join(parts)


def learning_curve_svg(
    history: Sequence[dict[str, Any]], title: str, best_epoch: int | None, base_lr: float | None = None
) -> str:
    """The SVG text for a run's log rows (log.csv's columns); with the recipe's `base_lr`, each
    learning-rate cut marked."""
    epochs = max((int(r["epoch"]) for r in history), default=1)
    losses = [("train loss", "#1f77b4", _values(history, "train_loss")), ("val loss", "#d62728", _values(history, "val_loss"))]
    # The selection key's share (a run logged before it has it for its kept epochs only) and
    # MGA survival beside the field's Acc.
    acc = [
        ("val Acc", "#2ca02c", _values(history, "val_acc")),
        ("planned right (the key)", "#9467bd", _values(history, "val_plan")),
        ("MGA survival", "#ff7f0e", _values(history, "val_mga")),
    ]
    cuts = lr_changes(history, base_lr) if base_lr is not None else []
    body = "\n".join(
        [
            f'<text x="{WIDTH / 2}" y="18" text-anchor="middle" font-weight="bold">{escape(title)}</text>',
            _panel(LEFT, "loss", losses, epochs, best_epoch, cuts),
            _panel(LEFT + PANEL_W + 60, "validation", acc, epochs, best_epoch, cuts),
        ]
    )
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" '
        f'font-family="sans-serif" font-size="11">\n<rect width="100%" height="100%" fill="white"/>\n{body}\n</svg>\n'
    )


def write_curve(path: Path, history: Sequence[dict[str, Any]], title: str, best_epoch: int | None, base_lr: float) -> None:
    """Writes the SVG whole under a temporary name, then renames it."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(learning_curve_svg(history, title, best_epoch, base_lr))
    tmp.replace(path)
