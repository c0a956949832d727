"""An MP4 of the animated face with the line's audio: frames rendered in numpy, piped to ffmpeg.

Each frame shows the face from the front (left two thirds), the mouth in three-quarter view (top
right) and the current phone, viseme and time (bottom right). Frames are raw RGB on ffmpeg's stdin
(imageio-ffmpeg's bundled binary), encoded H.264 yuv420p; the WAV is muxed as AAC from time 0: the
exported WAV already carries the rests the curves begin and end with, so mouth and sound agree.
Encoder and muxer run single-threaded in bit-exact mode with no metadata: the same line gives the
same bytes.
"""
from __future__ import annotations

import subprocess
import tempfile
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..atomic import atomic_path
from ..errors import PreviewError
from .line import Animation, ReportLine
from .look import FaceLook
from .render import ShadedOptions, render_shaded
from .sheet import label_font

CAPTION_BACKGROUND = (30, 32, 36)


@dataclass(frozen=True)
class VideoOptions:
    """fps: frames per second (default 30). size: frame width and height in pixels, even (default 512).
    crf, preset: libx264 quality (lower is better) and speed."""

    fps: float = 30.0
    size: int = 512
    crf: int = 18
    preset: str = "fast"


@dataclass(frozen=True)
class FrameLayout:
    """The panels of a ``size`` × ``size`` frame: front face, three-quarter mouth, caption."""

    size: int

    @property
    def split(self) -> int:
        return (2 * self.size // 3) // 2 * 2

    def panels(self) -> dict[str, tuple[int, int, int, int]]:
        """(left, top, width, height) of ``front``, ``three_quarter`` and ``caption``."""
        s, x = self.size, self.split
        return {"front": (0, 0, x, s), "three_quarter": (x, 0, s - x, s // 2), "caption": (x, s // 2, s - x, s - s // 2)}


def frame_count(duration_s: float, fps: float) -> int:
    return max(1, int(round(duration_s * fps)))


def _caption(width: int, height: int, line: ReportLine, animation: Animation, spans: np.ndarray, t: float, fonts) -> Image.Image:
    """Line id, the phone and viseme at ``t``, the time, the setting and a progress bar."""
    image = Image.new("RGB", (width, height), CAPTION_BACKGROUND)
    draw = ImageDraw.Draw(image)
    big, small = fonts
    current = np.flatnonzero((spans[:, 0] <= t) & (t < spans[:, 1]))
    phone = line.phones[current[0]] if len(current) else None
    pad = max(4, width // 20)
    draw.text((pad, pad), line.id, fill=(170, 175, 185), font=small)
    draw.text((pad, pad + height // 7), (phone.ipa or "|") if phone else "–", fill=(255, 255, 255), font=big)
    draw.text((pad, pad + height // 7 + height // 4), phone.viseme if phone else "rest", fill=(255, 214, 140), font=small)
    draw.text((pad, height - pad - height // 6), f"{t:5.2f} s", fill=(200, 200, 200), font=small)
    draw.text((pad, height - pad - height // 12), animation.label, fill=(150, 155, 165), font=small)
    # a progress bar: where in the line this frame is
    bar = int(round((width - 2 * pad) * min(t / max(animation.duration_s, 1e-9), 1.0)))
    draw.rectangle([pad, height - 4, pad + bar, height - 2], fill=(255, 214, 140))
    return image


def render_frames(line: ReportLine, animation: Animation, faces: np.ndarray, look: FaceLook, options: VideoOptions = VideoOptions()):
    """Yield the frames, (size, size, 3) uint8 each, at t = k / fps for k = 0 … round(duration · fps) − 1."""
    layout = FrameLayout(options.size)
    panels = layout.panels()
    views = {"front": look.frame("front", close=False), "three_quarter": look.frame("three_quarter")}
    shaded = {view: ShadedOptions(width=panels[view][2], height=panels[view][3], view=view, frame=frame)
              for view, frame in views.items()}
    spans = line.phone_spans()
    fonts = (label_font(max(12, options.size // 9)), label_font(max(9, options.size // 30)))
    n = frame_count(animation.duration_s, options.fps)
    chunk = 16  # posed meshes for this many frames at a time
    for first in range(0, n, chunk):
        times = np.arange(first, min(first + chunk, n)) / options.fps
        for t, points in zip(times, animation.points(times)):
            frame = np.empty((options.size, options.size, 3), dtype=np.uint8)
            for view in views:
                left, top, width, height = panels[view]
                frame[top:top + height, left:left + width] = render_shaded(points, faces, shaded[view], look.face_colors)
            left, top, width, height = panels["caption"]
            frame[top:top + height, left:left + width] = np.asarray(_caption(width, height, line, animation, spans, float(t), fonts))
            yield frame


def _rate(fps: float) -> str:
    fraction = Fraction(fps).limit_denominator(1001)
    return f"{fraction.numerator}/{fraction.denominator}"


def ffmpeg_command(ffmpeg: str, output: Path, size: int, fps: float, duration_s: float, audio: Path | None,
                   options: VideoOptions) -> list[str]:
    """The ffmpeg call: raw RGB on stdin (+ the WAV from time 0, padded or cut to the video)."""
    command = [ffmpeg, "-hide_banner", "-loglevel", "error", "-y", "-filter_threads", "1",
               "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{size}x{size}", "-r", _rate(fps), "-i", "pipe:0"]
    if audio is not None:
        command += ["-i", str(audio)]
    command += ["-map", "0:v", "-c:v", "libx264", "-preset", options.preset, "-crf", str(options.crf), "-pix_fmt", "yuv420p",
                "-threads", "1", "-flags:v", "+bitexact"]
    if audio is not None:
        command += ["-map", "1:a", "-af", f"apad,atrim=end={duration_s:.6f}",
                    "-ar", "48000", "-c:a", "aac", "-b:a", "128k", "-flags:a", "+bitexact"]
    command += ["-fflags", "+bitexact", "-map_metadata", "-1", "-map_chapters", "-1", "-movflags", "+faststart", str(output)]
    return command


def write_video(line: ReportLine, animation: Animation, faces: np.ndarray, look: FaceLook, path: Path | str,
                options: VideoOptions = VideoOptions()) -> tuple[Path, list[str]]:
    """Encode the animation to an MP4 (atomically) with the line's audio when it has some.

    Returns
    -------
    (Path, list of str)
        The MP4 and warnings (a line without audio gets a silent MP4 and says so).

    Raises
    ------
    PreviewError
        A bad size or fps, or ffmpeg failing (its message is included).
    """
    import imageio_ffmpeg

    if options.size < 64 or options.size % 2:
        raise PreviewError(f"video size {options.size}: use an even number of pixels, at least 64 (H.264 yuv420p needs even sizes)")
    if not options.fps > 0:
        raise PreviewError(f"fps {options.fps}: use a frame rate > 0, e.g. 30")
    warnings = []
    audio = line.audio
    if audio is None:
        warnings.append(f"{line.path}: the line has no audio (a rules-backend export); {Path(path).name} is silent — "
                        f"export with --backend espeak, or bake a recorded line, for sound")
    elif not audio.is_file():
        warnings.append(f"{line.path}: /outputs/wav names {audio.name}, which is missing; {Path(path).name} is silent")
        audio = None
    duration = frame_count(animation.duration_s, options.fps) / options.fps
    path = Path(path)
    with atomic_path(path) as temp, tempfile.TemporaryFile() as log:
        command = ffmpeg_command(imageio_ffmpeg.get_ffmpeg_exe(), temp, options.size, options.fps, duration, audio, options)
        try:
            process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=log)
        except OSError as error:
            raise PreviewError(f"{command[0]}: cannot run ffmpeg ({error.strerror}); reinstall imageio-ffmpeg") from None
        try:
            for frame in render_frames(line, animation, faces, look, options):
                process.stdin.write(frame.tobytes())
            process.stdin.close()
        except BrokenPipeError:
            pass
        except BaseException:
            process.kill()
            process.wait()
            raise
        code = process.wait()
        if code != 0:
            log.seek(0)
            message = log.read().decode("utf-8", "replace").strip().splitlines()
            raise PreviewError(f"{path}: ffmpeg failed (exit {code}): {message[-1] if message else 'no message'}")
    return path, warnings
