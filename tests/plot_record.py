"""Read back what a report plot shows: each axes' legend entries, and whether the legend lies over the data area.

:func:`record_figures` wraps a plot module's ``_save`` so that every figure is laid out and
drawn (as ``_save`` does), then described, then written as before.
"""

from __future__ import annotations

from pathlib import Path


def record_figures(monkeypatch, module) -> list[dict]:
    """Figures written through ``module._save`` from now on: ``{"name", "axes": [{"labels", "legend_over_data"}]}``."""
    records: list[dict] = []
    original = module._save

    def recording(fig, path, *args, **kwargs):
        fig.tight_layout()
        fig.canvas.draw()
        axes = []
        for ax in fig.axes:
            legend = ax.get_legend()
            if legend is None:
                axes.append({"labels": [], "legend_over_data": False})
                continue
            box, area = legend.get_window_extent(), ax.get_window_extent()
            axes.append({"labels": [t.get_text() for t in legend.get_texts()], "legend_over_data": box.overlaps(area)})
        records.append({"name": Path(path).name, "axes": axes})
        return original(fig, path, *args, **kwargs)

    monkeypatch.setattr(module, "_save", recording)
    return records
