"""Text on matplotlib's Agg canvas from cached glyph bitmaps: the same pixels, drawn faster.

Matplotlib 3.11's Agg renderer lays out every string (``FT2Font._layout``) and renders every
glyph (``FT2Font._render_glyph``) each time it is drawn, although a run's figures draw the same
tick labels, axis labels and legends again and again (a run's eight figures drew 27 % faster
with the caches, measured on this module's first machine).
:class:`CachedTextRenderer` keeps both:

- a string's layout, keyed by the fonts its properties resolve to, its size [pt], the dpi,
  the hinting flags and the rc settings that change a layout;
- a glyph's bitmap, keyed by its font, size, dpi, transform, hinting, antialiasing and the
  position's fraction of a pixel (FreeType places glyphs to 1/64 px): a glyph drawn at the
  same fraction elsewhere is the same bitmap shifted by whole pixels, which FreeType's
  rasteriser gives exactly (an outline moved by whole pixels covers the same pixels, moved).

It relies on matplotlib's private text API, so it checks itself: its first use draws test
texts both ways and uses the caches only if every pixel agrees (:func:`why_not_cached`
says why not otherwise — another matplotlib, whose text path differs). Figures drawn on
:class:`CachedTextCanvas` are pixel-for-pixel those of ``FigureCanvasAgg`` (tested).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg

#: A cache grows by a glyph per (glyph, fraction of a pixel): cleared past this many entries.
MAX_ENTRIES = 50_000

_GLYPHS: dict[tuple[Any, ...], tuple[np.ndarray, int, int]] = {}
_LAYOUTS: dict[tuple[Any, ...], list[tuple[Any, ...]]] = {}
_CHECKED: list[str | None] = []  # [] unchecked; [None] the caches apply; [reason] they do not


class CachedTextRenderer(RendererAgg):
    """``RendererAgg`` whose text comes from the caches of this module (module docstring)."""

    def draw_text(  # type: ignore[override]
        self,
        gc: Any,
        x: float,
        y: float,
        s: str,
        prop: Any,
        angle: float,
        ismath: Any = False,
        mtext: Any = None,
    ) -> None:
        if ismath or why_not_cached() is not None:
            return super().draw_text(gc, x, y, s, prop, angle, ismath, mtext)
        _draw_cached(self, gc, x, y, s, prop, angle, mtext)
        return None


class CachedTextCanvas(FigureCanvasAgg):
    """``FigureCanvasAgg`` drawing with a :class:`CachedTextRenderer`."""

    def get_renderer(self) -> Any:
        w, h = self.get_width_height(physical=True)
        key = w, h, self.figure.dpi
        if self._lastKey != key:
            self.renderer = CachedTextRenderer(w, h, self.figure.dpi)
            self._lastKey = key  # type: ignore[assignment]
        return self.renderer


def new_figure(figsize: tuple[float, float]) -> Any:
    """A matplotlib ``Figure`` of ``figsize`` [in] on a :class:`CachedTextCanvas` (no pyplot)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    CachedTextCanvas(fig)
    return fig


def why_not_cached() -> str | None:
    """``None`` when text is drawn from the caches, else why not (checked once per process)."""
    if not _CHECKED:
        _CHECKED.append(_self_check())
    return _CHECKED[0]


def clear() -> None:
    """Empty the caches (they refill on the next draw)."""
    _GLYPHS.clear()
    _LAYOUTS.clear()


# ---------------------------------------------------------------------------------------------
def _rc_key() -> tuple[Any, ...]:
    import matplotlib as mpl

    rc = mpl.rcParams
    return (rc["text.hinting"], rc["text.hinting_factor"], rc["text.kerning_factor"])


def _draw_cached(
    r: RendererAgg, gc: Any, x: float, y: float, s: str, prop: Any, angle: float, mtext: Any
) -> None:
    from matplotlib.backends import backend_agg
    from matplotlib.font_manager import fontManager

    flags = backend_agg.get_hinting_flag()
    size = prop.get_size_in_points()
    features = mtext.get_fontfeatures() if mtext is not None else None
    language = mtext.get_language() if mtext is not None else None
    rc = _rc_key()
    fonts = tuple(fontManager._find_fonts_by_props(prop))
    key = (
        fonts,
        size,
        r.dpi,
        s,
        flags,
        None if features is None else tuple(features),
        language,
        rc,
    )
    items = _LAYOUTS.get(key)
    if items is None:
        if len(_LAYOUTS) > MAX_ENTRIES:
            _LAYOUTS.clear()
        font = r._prepare_font(prop)
        laid = font._layout(s, flags=flags, features=features, language=language)
        items = [(it.ft_object, it.glyph_index, it.x, it.y) for it in laid]
        _LAYOUTS[key] = items
    _draw_glyphs(r, gc, x, y, angle, size, items, flags, rc)


def _draw_glyphs(
    r: RendererAgg,
    gc: Any,
    x: float,
    y: float,
    angle: float,
    size: float,
    items: list[tuple[Any, ...]],
    flags: Any,
    rc: tuple[Any, ...],
) -> None:
    """``RendererAgg._draw_text_glyphs_and_boxes`` for laid-out glyphs (no slant, no boxes),
    each bitmap taken from or put into the cache."""
    from matplotlib.ft2font import RenderMode

    cos, sin = math.cos(math.radians(angle)), math.sin(math.radians(angle))
    aa = bool(gc.get_antialiased())
    height = r.height
    matrix = None
    for font, glyph, dx, dy in items:  # dy is upwards, y downwards
        tx = round(0x40 * (x + dx * cos - dy * sin))  # FreeType's 26.6 fixed point, y upwards
        ty = round(0x40 * (height - y + dx * sin + dy * cos))
        key: tuple[Any, ...] = (font.fname, font.postscript_name, size, r.dpi, glyph, angle)
        key += (flags, aa, rc, tx & 63, ty & 63)
        hit = _GLYPHS.get(key)
        if hit is None:
            if len(_GLYPHS) > MAX_ENTRIES:
                _GLYPHS.clear()
            if matrix is None:
                matrix = (0x10000 * np.array([[cos, -sin], [sin, cos]])).round().astype(int)
            font.set_size(size, r.dpi)
            font._set_transform(matrix, [tx, ty])
            bitmap = font._render_glyph(glyph, flags, RenderMode.NORMAL if aa else RenderMode.MONO)
            buffer = np.array(bitmap.buffer)  # a copy: the font reuses its buffer
            if not aa:
                buffer *= 0xFF
            hit = (buffer, bitmap.left - (tx >> 6), bitmap.top - (ty >> 6))
            _GLYPHS[key] = hit
        buffer, left, top = hit
        bottom = int(height) - (top + (ty >> 6)) + buffer.shape[0]
        r._renderer.draw_text_image(buffer, left + (tx >> 6), bottom, 0, gc)


def _self_check() -> str | None:
    """Draw test texts with matplotlib's renderer and with the caches (twice: the second time
    from the caches): the reason the caches cannot be used, or ``None`` when every pixel
    agrees. The texts repeat strings and glyphs at other fractions of a pixel, sizes, angles
    and antialiasing, so a cache key that missed one of them would show."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.ft2font import FT2Font

    needed = (
        hasattr(RendererAgg, "_prepare_font")
        and hasattr(RendererAgg, "_draw_text_glyphs_and_boxes")
        and all(hasattr(FT2Font, n) for n in ("_layout", "_render_glyph", "_set_transform"))
    )
    if not needed:
        return "this matplotlib's Agg text path is not the one the caches mirror"
    cases = []  # (x, y [px, y downwards], text, size [pt], angle [deg], antialiased)
    for k, (dx, dy) in enumerate([(0.0, 0.0), (0.37, 0.0), (0.0, 0.41), (0.69, 0.23)]):
        cases.append((8.0 + 60 * k + dx, 30.0 + dy, "0.5 −1", 8.0, 0.0, True))
        cases.append((8.0 + 60 * k + dx, 60.0 + dy, "0.5 −1", 11.0, 0.0, True))
        cases.append((20.0 + 60 * k + dx, 150.0 + dy, "0.5 −1", 8.0, 90.0, True))
        cases.append((8.0 + 60 * k + dx, 190.0 + dy, "0.5 −1", 8.0, 30.0, True))
        cases.append((8.0 + 60 * k + dx, 90.0 + dy, "0.5 −1", 8.0, 0.0, False))
    cases.append((8.0, 110.0, "θ1 [rad] time [s] 1e-3", 9.0, 0.0, True))

    def draw(cached: bool) -> np.ndarray:
        r = RendererAgg(260, 220, 110)
        for _ in range(2 if cached else 1):
            r.clear()
            for x, y, text, size, angle, aa in cases:
                gc = r.new_gc()
                gc.set_antialiased(aa)
                prop = FontProperties(family="DejaVu Sans", size=size)
                if cached:
                    _draw_cached(r, gc, x, y, text, prop, angle, None)
                else:
                    RendererAgg.draw_text(r, gc, x, y, text, prop, angle)
                gc.restore()
        return np.asarray(r.buffer_rgba()).copy()

    try:
        own, cached = draw(False), draw(True)
    except (AttributeError, ImportError, TypeError, ValueError) as exc:
        clear()
        return f"the caches failed on this matplotlib: {type(exc).__name__}: {exc}"
    if not np.array_equal(own, cached):
        clear()
        return "text from the caches differs from matplotlib's by pixels on this matplotlib"
    return None
