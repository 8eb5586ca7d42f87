"""What the demo video draws on top of each rendered frame (Pillow): force and push
arrows, the caption and the hand-mode timeline. Pixels are image coordinates; times in
seconds."""

from __future__ import annotations

import numpy as np

MODE_NAMES = ("idle", "reaching", "in contact", "releasing")
"""Caption text per logged ``hand_mode`` value (the planner's Algorithm-1 modes)."""
MODE_COLORS = ((150, 150, 150), (230, 160, 30), (220, 50, 40), (70, 130, 220))
"""RGB of the hand modes idle, reaching, in contact, releasing."""
PUSH_RGB = (120, 60, 190)
"""RGB of the push arrow and its timeline span."""


class Overlay:
    """Arrows, the caption and a timeline drawn onto a rendered frame (Pillow). Arrows are
    drawn at twice the size in a small layer and scaled down (anti-aliased edges).

    The frame is three bands: the caption on top (:attr:`caption_height`), the rendered
    scene (:attr:`scene_height` rows from :attr:`scene_top`), the timeline at the bottom;
    nothing but the arrows and their labels is drawn over the scene."""

    SUPERSAMPLE = 2
    CAPTION_ROWS = 3

    def __init__(self, width: int, height: int):
        from matplotlib import font_manager
        from PIL import ImageFont

        self.size = (width, height)
        bold = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans",
                                                                 weight="bold"))
        regular = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans"))
        self.scale = k = height / 720.0
        self.title_font = ImageFont.truetype(bold, max(8, int(30 * k)))
        self.font = ImageFont.truetype(regular, max(8, int(24 * k)))
        self.small_font = ImageFont.truetype(regular, max(8, int(19 * k)))
        self.banner_font = ImageFont.truetype(bold, max(8, int(30 * k)))
        self.caption_height = int(round(k * (26 + 36 * self.CAPTION_ROWS)))
        self.timeline_height = int(round(84 * k))
        self.scene_top = self.caption_height
        self.scene_height = height - self.caption_height - self.timeline_height
        if self.scene_height < 16:
            raise ValueError(f"a {width} x {height} frame leaves no room for the scene")

    def frame(self, scene: np.ndarray) -> np.ndarray:
        """The (height, width, 3) frame with the rendered ``scene`` (scene_height, width,
        3) in its middle band and the caption and timeline bands blank."""
        width, height = self.size
        frame = np.full((height, width, 3), 255, dtype=np.uint8)
        frame[self.scene_top: self.scene_top + self.scene_height] = scene
        return frame

    def compose(self, image: np.ndarray, arrows, lines, timeline, banner: str = "") -> np.ndarray:
        """``image``: the frame (:meth:`frame`); ``arrows``: (tail_uv, tip_uv, rgb, label,
        label_at_tail[, alpha]) in frame pixels; ``lines``: caption rows (text, rgb, bold);
        ``timeline``: (fraction, [(start, stop, rgb)], push_span, end_time_s);
        ``banner``: a line drawn large, white on red, at the right of the caption band ("" for
        none)."""
        from PIL import Image, ImageDraw

        k = self.scale
        base = Image.fromarray(image).convert("RGBA")
        for tail, tip, rgb, _, _, *alpha in arrows:
            if np.all(np.isfinite(tail)) and np.all(np.isfinite(tip)):
                self._pastedraw_arrow(base, np.asarray(tail), np.asarray(tip), rgb,
                                  alpha[0] if alpha else 1.0)
        layer = Image.new("RGBA", self.size, (0, 0, 0, 0))
        draw = ImageDraw.Draw(layer)
        for tail, tip, rgb, label, at_tail, *_ in arrows:
            if label and np.all(np.isfinite(tail)) and np.all(np.isfinite(tip)):
                direction = np.asarray(tip) - np.asarray(tail)
                unit = direction / max(np.linalg.norm(direction), 1e-9)
                anchor = (np.asarray(tail) - unit * 60 * k if at_tail
                          else np.asarray(tip) + unit * 45 * k)
                draw_label(draw, anchor, label, self.font, rgb, 5 * k)
        x0, y0, row_height = 22 * k, 14 * k, 36 * k
        for row, (text, rgb, bold) in enumerate(lines[: self.CAPTION_ROWS]):
            draw.text((x0, y0 + row * row_height), text, fill=(*rgb, 255),
                      font=self.title_font if bold else self.font)
        if banner:
            box = draw.textbbox((0, 0), banner, font=self.banner_font)
            w, h = box[2] - box[0], box[3] - box[1]
            # In the caption band, right of the caption rows.
            widest = max(draw.textbbox((0, 0), text, font=self.title_font if bold
                                       else self.font)[2] for text, _, bold in lines)
            x = max(self.size[0] - w - 40 * k, x0 + widest + 40 * k)
            y = 0.5 * (self.caption_height - h) - 4 * k
            draw.rounded_rectangle((x - 18 * k, y - 10 * k, x + w + 18 * k, y + h + 16 * k),
                                   radius=10 * k, fill=(200, 30, 30, 235))
            draw.text((x, y - box[1]), banner, fill=(255, 255, 255, 255),
                      font=self.banner_font)
        self._timeline(draw, *timeline)
        return np.asarray(Image.alpha_composite(base, layer).convert("RGB"))

    def _timeline(self, draw, fraction, spans, push_span, end_time_s) -> None:
        """The run's hand modes as a colored bar, the push above it, a cursor at ``t``."""
        k = self.scale
        width, height = self.size
        left, right = 40 * k, width - 40 * k
        top, bottom = height - 34 * k, height - 20 * k
        span = right - left
        for start, stop, rgb in spans:
            draw.rectangle((left + start * span, top, left + stop * span, bottom),
                           fill=(*rgb, 255))
        if push_span is not None:
            a, b = push_span
            draw.rectangle((left + a * span, top - 7 * k, left + max(b, a + 0.004) * span,
                            top - 2 * k), fill=(*PUSH_RGB, 255))
        cursor = left + fraction * span
        draw.rectangle((cursor - 2 * k, top - 9 * k, cursor + 2 * k, bottom + 5 * k),
                       fill=(20, 20, 20, 255))
        x, y = left, top - 36 * k
        legend = [*zip(MODE_NAMES, MODE_COLORS, strict=True), ("push", PUSH_RGB)]
        for name, rgb in legend:
            draw.rectangle((x, y + 6 * k, x + 14 * k, y + 20 * k), fill=(*rgb, 255))
            draw.text((x + 20 * k, y), name, fill=(40, 40, 40, 255), font=self.small_font)
            x += 20 * k + draw.textbbox((0, 0), name, font=self.small_font)[2] + 26 * k
        text = f"0 - {end_time_s:.1f} s"
        w = draw.textbbox((0, 0), text, font=self.small_font)[2]
        draw.text((right - w, y), text, fill=(90, 90, 90, 255), font=self.small_font)

    def _pastedraw_arrow(self, base, tail, tip, rgb, alpha: float = 1.0) -> None:
        """An anti-aliased arrow: drawn at SUPERSAMPLE x in a layer around it, reduced."""
        from PIL import Image, ImageDraw

        s, k = self.SUPERSAMPLE, self.scale
        margin = 24 * k
        lo = np.floor(np.minimum(tail, tip) - margin).astype(int)
        hi = np.ceil(np.maximum(tail, tip) + margin).astype(int)
        size = hi - lo
        if np.any(size <= 0) or np.any(size > 4 * np.array(self.size)):
            return
        layer = Image.new("RGBA", tuple(int(v) * s for v in size), (0, 0, 0, 0))
        draw_arrow(ImageDraw.Draw(layer), s * (tail - lo), s * (tip - lo), rgb, 10 * k * s,
               34 * k * s)
        layer = layer.reduce(s)
        if alpha < 1.0:
            layer.putalpha(layer.getchannel("A").point(lambda a: int(a * alpha)))
        # Clip to the frame (Pillow wants a non-negative destination).
        crop = np.maximum(-lo, 0)
        layer = layer.crop((int(crop[0]), int(crop[1]), layer.width, layer.height))
        dest = np.maximum(lo, 0)
        if dest[0] < base.width and dest[1] < base.height:
            base.alpha_composite(layer, dest=(int(dest[0]), int(dest[1])))


def draw_arrow(draw, tail, tip, rgb, width, head) -> None:
    """A filled arrow from ``tail`` to ``tip`` (pixels) with a white outline."""
    direction = tip - tail
    length = float(np.linalg.norm(direction))
    if length < 1e-6:
        return
    d = direction / length
    n = np.array([-d[1], d[0]])
    head = min(head, 0.6 * length)
    base = tip - head * d
    half = 0.5 * width
    shaft = [tail + half * n, base + half * n, base + head * 0.55 * n, tip,
             base - head * 0.55 * n, base - half * n, tail - half * n]
    outline = [tuple(p) for p in shaft]
    draw.polygon(outline, fill=(*rgb, 255), outline=(255, 255, 255, 255),
                 width=max(1, int(width * 0.35)))


def draw_label(draw, anchor, text, font, rgb, pad) -> None:
    box = draw.textbbox((0, 0), text, font=font)
    w, h = box[2] - box[0], box[3] - box[1]
    x, y = anchor[0] - 0.5 * w, anchor[1] - 0.5 * h
    draw.rounded_rectangle((x - pad, y - pad, x + w + pad, y + h + pad * 1.6),
                           radius=pad, fill=(255, 255, 255, 225))
    draw.text((x, y - box[1] + 0.3 * pad), text, fill=(*rgb, 255), font=font)


def mode_spans(times_s, modes) -> list:
    """(start fraction, stop fraction, rgb) of every run of one hand mode."""
    t = np.asarray(times_s, dtype=float)
    span = max(t[-1] - t[0], 1e-9)
    modes = np.round(np.nan_to_num(np.asarray(modes, dtype=float))).astype(int) % 4
    changes = np.flatnonzero(np.diff(modes)) + 1
    starts = np.concatenate([[0], changes])
    stops = np.concatenate([changes, [len(t) - 1]])
    return [((t[a] - t[0]) / span, (t[b] - t[0]) / span, MODE_COLORS[modes[a]])
            for a, b in zip(starts, stops, strict=True)]
