"""Matplotlib plumbing: the Agg backend, one house style, figures as inline PNG data URIs.

Mathtext is switched off in the house style: untrusted text (units, controller names) is drawn
literally, and a stray ``$`` can never make a figure fail to parse. Figures are only drawn
inside :func:`styled`. PNG metadata is dropped so the same inputs give the same bytes.
"""

from __future__ import annotations

import base64
import io
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import Any

import matplotlib

matplotlib.use("Agg", force=True)

import matplotlib.pyplot as plt
from matplotlib.figure import Figure as MplFigure
from matplotlib.typing import RcKeyType

DPI = 96
BLUE = "#1f4fd1"  # certified zero level / certified cells
RED = "#d62728"  # leaking (undecided)
DARK_RED = "#7f0000"  # proven violation
GREEN = "#2ca02c"
GREY = "#8c8c8c"
PALE_GREEN = "#d9ecd9"
WHITE = "#ffffff"

STYLE: dict[RcKeyType, Any] = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "figure.dpi": DPI,
    "savefig.dpi": DPI,
    "text.usetex": False,
    "text.parse_math": False,
    "svg.fonttype": "none",
}


@dataclass
class Figure:
    """One figure of the report: its image, words a reader needs without the image."""

    key: str
    title: str
    caption: str
    alt: str
    data_uri: str
    notes: list[str] = field(default_factory=list)


def new_figure(
    width: float,
    height: float,
    *,
    right: float = 0.3,
    left: float = 0.75,
    bottom: float = 0.55,
    top: float = 0.4,
    wspace: float = 0.35,
    hspace: float = 0.45,
) -> MplFigure:
    """A figure outside pyplot's global registry (no leaks across reports).

    Margins are fixed in inches (``right`` leaves room for legends placed outside the axes):
    an automatic layout engine costs as much as drawing the figure twice."""
    fig = MplFigure(figsize=(width, height), dpi=DPI)
    fig.subplots_adjust(
        left=left / width,
        right=1.0 - right / width,
        bottom=bottom / height,
        top=1.0 - top / height,
        wspace=wspace,
        hspace=hspace,
    )
    return fig


def to_data_uri(fig: MplFigure) -> str:
    """The figure as a base64 PNG data URI."""
    buf = io.BytesIO()
    with plt.rc_context(STYLE):
        fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def styled() -> AbstractContextManager[None]:
    """A context manager applying the house style while a figure is drawn."""
    return plt.rc_context(STYLE)
