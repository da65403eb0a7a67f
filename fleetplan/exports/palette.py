"""One colour per vehicle, the same in plan.geojson and plan.png."""

from __future__ import annotations

import colorsys

# matplotlib's tab10: distinct, readable on white, and familiar
TAB10 = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
         "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")


def vehicle_colours(names) -> dict[str, str]:
    names = list(names)
    if len(names) <= len(TAB10):
        return dict(zip(names, TAB10))
    out = {}
    for k, name in enumerate(names):
        # golden-ratio hue steps keep neighbours apart for any fleet size
        h = (k * 0.61803398875) % 1.0
        r, g, b = colorsys.hsv_to_rgb(h, 0.75, 0.85 if k % 2 else 0.65)
        out[name] = "#{:02x}{:02x}{:02x}".format(int(r * 255), int(g * 255), int(b * 255))
    return out
