"""Evaluation videos: the camera image with the wrist wrench drawn beside it, as MP4 (H.264 when available) or GIF."""

from __future__ import annotations

from pathlib import Path

import numpy as np

PANEL_HEIGHT = 256


def _resize(frame: np.ndarray, height: int) -> np.ndarray:
    from PIL import Image

    width = round(frame.shape[1] * height / frame.shape[0])
    return np.asarray(Image.fromarray(frame).resize((width, height), Image.NEAREST))


class WrenchPanel:
    """A matplotlib plot of the whole episode's force and torque with a cursor at the current step.

    The plot is rendered once; each frame copies it and paints the cursor column in numpy (matplotlib redraws would
    cost ~50 ms per frame on a small CPU).
    """

    def __init__(self, wrenches: np.ndarray, fps: float, height: int = PANEL_HEIGHT):
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        dpi = 100
        figure = Figure(figsize=(1.6 * height / dpi, height / dpi), dpi=dpi, layout="constrained")
        canvas = FigureCanvasAgg(figure)
        t = np.arange(len(wrenches)) / fps
        axes = figure.subplots(2, 1, sharex=True)
        for i, name in enumerate("xyz"):
            axes[0].plot(t, wrenches[:, i], lw=1, label=f"F{name}")
            axes[1].plot(t, wrenches[:, 3 + i], lw=1, label=f"T{name}")
        axes[0].set_ylabel("force (N)", fontsize=7)
        axes[1].set_ylabel("torque (N m)", fontsize=7)
        axes[1].set_xlabel("time (s)", fontsize=7)
        for ax in axes:
            ax.tick_params(labelsize=6)
            ax.legend(fontsize=5, ncol=3, loc="upper left")
            ax.grid(alpha=0.3)
        canvas.draw()
        self.background = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        rows = self.background.shape[0]
        # Pixel column of every time step and the pixel rows each axes covers (matplotlib's origin is bottom-left).
        self.columns = np.round(axes[0].transData.transform(np.c_[t, np.zeros_like(t)])[:, 0]).astype(int)
        self.spans = []
        for ax in axes:
            box = ax.get_window_extent()
            self.spans.append((max(0, int(rows - box.y1)), min(rows, int(rows - box.y0))))

    def frame(self, index: int) -> np.ndarray:
        image = self.background.copy()
        column = int(np.clip(self.columns[index], 0, image.shape[1] - 1))
        for top, bottom in self.spans:
            image[top:bottom, column] = 0
        return image


def compose_frames(frames: list[np.ndarray], wrenches: list[np.ndarray], fps: float,
                   captions: list[str] | None = None) -> np.ndarray:
    """(T, H, W, 3) uint8: each camera frame scaled to the panel height, the wrench plot on its right."""
    wrenches = np.asarray(wrenches, dtype=np.float32).reshape(len(wrenches), 6)
    panel = WrenchPanel(wrenches, fps)
    out = []
    for i, frame in enumerate(frames):
        left = _resize(np.asarray(frame, dtype=np.uint8), PANEL_HEIGHT)
        right = panel.frame(i)
        if right.shape[0] != PANEL_HEIGHT:
            right = _resize(right, PANEL_HEIGHT)
        image = np.concatenate([left, right], axis=1)
        if captions:
            image = _caption(image, captions[i])
        out.append(image)
    stacked = np.stack(out)
    # H.264 needs even sides.
    return stacked[:, : stacked.shape[1] // 2 * 2, : stacked.shape[2] // 2 * 2]


def _caption(image: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    canvas = Image.fromarray(image)
    ImageDraw.Draw(canvas).text((4, 4), text, fill=(255, 255, 0))
    return np.asarray(canvas)


# MP4 encoders in order of preference: H.264 (libx264, or Cisco's OpenH264 in builds without x264), then FFmpeg's
# built-in MPEG-4 Part 2 encoder, which every FFmpeg (and so every PyAV wheel or build) has.
MP4_CODECS = ("libx264", "libopenh264", "mpeg4")


def write_video(frames: np.ndarray, path: Path, fps: float) -> Path:
    """Write `frames` to `path`, a GIF when it is named .gif, else an MP4 through PyAV with the first encoder of
    MP4_CODECS that works (a note names the codec when it is not H.264). Returns `path`; never another file."""
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        iio.imwrite(path, frames, plugin="pillow", duration=1000 / fps, loop=0)
        return path
    failures = []
    for codec in MP4_CODECS:
        try:
            iio.imwrite(path, frames, plugin="pyav", codec=codec, fps=fps)
        except Exception as error:  # the codec is missing from this FFmpeg build, or cannot open
            failures.append(f"{codec}: {(str(error).splitlines() or [''])[0]}")
            continue
        if failures:
            print(f"note: no H.264 encoder in this PyAV build ({'; '.join(failures)}); wrote {path} with {codec}")
        return path
    path.unlink(missing_ok=True)
    raise RuntimeError(f"cannot write {path}: no MP4 encoder of PyAV works ({'; '.join(failures)}); "
                       "name the video .gif to write a GIF instead")
