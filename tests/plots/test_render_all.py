"""render_all: every format from one layout pass; the PNG is the one render writes."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from emgdz.plots.style import figure, render, render_all  # noqa: E402


def _fig(extra: bool = False):
    fig, ax = figure(2, 2, width=6.0, height=4.0)
    rng = np.random.default_rng(0)
    for k, a in enumerate(ax.flat):
        a.plot(rng.normal(size=50).cumsum(), label=f"series {k}")
        a.set_title(f"panel {k} with a long title")
        a.set_ylabel("torque (N·m)")
    if extra:
        ax[0, 0].plot([0, 50], [-5, 5], lw=3)
    fig.legend(loc="outside upper center")
    return fig


def _render(fig_maker, how):
    fig = fig_maker()
    try:
        return how(fig)
    finally:
        plt.close(fig)


def test_png_is_renders_and_pdf_is_a_pdf_of_the_same_size():
    old_png, old_pdf = _render(_fig, lambda f: (render(f, "png"), render(f, "pdf")))
    fig = _fig()
    engine = fig.get_layout_engine()
    new_png, new_pdf = render_all(fig, ("png", "pdf"))
    assert fig.get_layout_engine() is engine            # restored for later use
    plt.close(fig)
    assert new_png == old_png
    assert new_pdf.startswith(b"%PDF") and abs(len(new_pdf) - len(old_pdf)) < 0.05 * len(old_pdf)


def test_another_picture_gives_other_bytes():
    """The identity above can fail: one more line changes the PNG."""
    png = _render(_fig, lambda f: render_all(f)[0])
    assert _render(lambda: _fig(extra=True), lambda f: render_all(f)[0]) != png


@pytest.mark.parametrize("fmts", [("png",), ("pdf", "png")])
def test_formats_in_order(fmts):
    out = _render(_fig, lambda f: render_all(f, fmts))
    assert len(out) == len(fmts)
    for fmt, data in zip(fmts, out, strict=True):
        assert data.startswith(b"%PDF" if fmt == "pdf" else b"\x89PNG")


def test_an_axes_locator_falls_back_to_render():
    from mpl_toolkits.axes_grid1.inset_locator import inset_axes

    def with_inset():
        fig = _fig()
        inset_axes(fig.axes[0], width="30%", height="30%").plot([0, 1])
        return fig

    fig = with_inset()
    assert any(a.get_axes_locator() is not None for a in fig.axes)
    plt.close(fig)
    png, pdf = _render(with_inset, render_all)
    assert png == _render(with_inset, lambda f: render(f, "png")) and pdf.startswith(b"%PDF")
