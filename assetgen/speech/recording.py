"""Recorded dialogue as studios deliver it, turned into the 16-bit PCM WAV every consumer plays.

Read with soundfile (libsndfile): WAV in every flavour (WAVE_FORMAT_EXTENSIBLE, 8-bit unsigned, 16/24/32-bit
integer, 32/64-bit float), RF64, FLAC, OGG Vorbis/Opus, AIFF and MP3, any sample rate, any channel count.
What libsndfile cannot open (AAC/M4A, or MP3 with an older libsndfile) is decoded by the ffmpeg that
imageio-ffmpeg bundles. The samples keep their rate and channels; only the encoding changes: float → 16-bit
by rounding with clipping, so the same file always gives the same bytes.
"""
from __future__ import annotations

import io
import struct
import subprocess
import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import TimingFileError
from .timing.source import MAX_TIMING_SECONDS

FFMPEG_ONLY = (".m4a", ".aac", ".mp4", ".wma")
FFMPEG_TIMEOUT_S = 300  # an hour of AAC decodes in well under a minute


@dataclass(frozen=True)
class Recording:
    wav: bytes  # 16-bit PCM WAV, the original rate and channels
    sample_rate: int
    channels: int
    seconds: float
    source: str  # what the file was, e.g. "WAVEX PCM_24, 48000 Hz, 2 channels"
    warnings: tuple[str, ...] = ()  # clipping, silence, a take too short to hold a line


def read_recording(path: str | Path) -> Recording:
    """The recording at ``path`` as 16-bit PCM WAV; ``TimingFileError`` naming the file when it cannot be read."""
    import soundfile

    path = Path(path)
    if not path.is_file():
        raise TimingFileError(f"{path}: audio file not found; check the path")
    samples = rate = None
    source = ""
    if path.suffix.lower() not in FFMPEG_ONLY:
        try:
            info = soundfile.info(str(path))
            _check_length(path, info.frames, info.samplerate)
            _check_whole(path, info.samplerate * info.channels, info.subtype)  # before reading: an hour of 8 channels is 5 GB of floats
            samples, rate = soundfile.read(str(path), dtype="float32", always_2d=True)
            source = f"{info.format} {info.subtype}, {rate} Hz, {info.channels} channel{'s' if info.channels > 1 else ''}"
        except (RuntimeError, TypeError, ValueError):  # libsndfile's "unknown format" and friends (LibsndfileError)
            samples = None
    if samples is None:
        samples, rate, source = _decode_with_ffmpeg(path)
        _check_length(path, len(samples), rate)
    if len(samples) == 0:
        raise TimingFileError(f"{path}: the recording holds no samples; export it again")
    if not np.isfinite(samples).all():
        raise TimingFileError(f"{path}: the recording holds NaN or infinite samples; export it again")
    return Recording(_wav16(samples, int(rate)), int(rate), samples.shape[1], len(samples) / rate, source,
                     _warnings(path, samples, int(rate)))


BITS = {"PCM_U8": 8, "PCM_S8": 8, "PCM_16": 16, "PCM_24": 24, "PCM_32": 32, "FLOAT": 32, "DOUBLE": 64, "ULAW": 8, "ALAW": 8}


def _check_whole(path: Path, samples_per_s: int, subtype: str) -> None:
    """A WAV (RIFF or RF64) whose data chunk holds fewer bytes than its header says was cut short (a copy or an upload
    that stopped): libsndfile reads what is there, which would bake a fraction of the take as if it were all of it.
    A size the writer left open (0, or 0xFFFFFFFF from a stream) says nothing."""
    with open(path, "rb") as f:
        head = f.read(12)
        if len(head) < 12 or head[8:12] != b"WAVE" or head[:4] not in (b"RIFF", b"RF64"):
            return
        size = path.stat().st_size
        declared = None
        while True:
            chunk = f.read(8)
            if len(chunk) < 8:
                return
            name, length = chunk[:4], struct.unpack("<I", chunk[4:])[0]
            if name == b"ds64" and length >= 16:  # RF64: the data chunk's size is here, in 64 bits
                body = f.read(16)
                if len(body) < 16:
                    return
                declared = struct.unpack("<Q", body[8:16])[0]
                f.seek(length - 16, 1)
            elif name == b"data":
                declared = length if head[:4] == b"RIFF" or length != 0xFFFFFFFF else declared
                break
            else:
                f.seek(length + (length & 1), 1)
        present = size - f.tell()
    if declared in (None, 0, 0xFFFFFFFF) or declared <= present:
        return
    if subtype in BITS:
        rate = samples_per_s * BITS[subtype] / 8  # bytes a second
        held = f"{declared / rate:.2f} s of audio, the file only {present / rate:.2f} s"
    else:  # a compressed WAV: its bytes say how much is missing, not how long
        held = f"{declared} bytes of audio, the file only {present}"
    raise TimingFileError(f"{path}: the file was cut short: its header holds {held}; copy or export the whole take again")


def _check_length(path: Path, frames: int, rate: int) -> None:
    if rate <= 0:
        raise TimingFileError(f"{path}: the recording's sample rate is {rate} Hz; export it again")
    if frames / rate > MAX_TIMING_SECONDS:
        raise TimingFileError(f"{path}: the recording lasts {frames / rate:.0f} s; a line's recording lasts at most "
                              f"{MAX_TIMING_SECONDS:g} s: split it into lines")


CLIPPED = 0.999  # |sample| at or above this is taken as clipped
CLIPPED_SHARE = 1e-3  # more than this share of clipped samples is worth a warning
SILENT_RMS = 1e-4  # about -80 dBFS
SHORTEST_S = 0.25  # a take shorter than this cannot hold a spoken line


def _warnings(path: Path, samples: np.ndarray, rate: int) -> tuple[str, ...]:
    out = []
    seconds = len(samples) / rate
    if seconds < SHORTEST_S:
        out.append(f"{path.name} lasts only {seconds:.3f} s; is it the right take?")
    clipped = float((np.abs(samples) >= CLIPPED).mean())
    if clipped > CLIPPED_SHARE:
        out.append(f"{path.name} clips: {100 * clipped:.1f}% of its samples are at full scale; record it again lower if you can")
    if float(np.sqrt((samples.astype(np.float64) ** 2).mean())) < SILENT_RMS:
        out.append(f"{path.name} is silent (below -80 dBFS); is it the right file?")
    return tuple(out)


def _wav16(samples: np.ndarray, rate: int) -> bytes:
    pcm = np.clip(np.round(samples * 32767.0), -32768, 32767).astype("<i2")
    out = io.BytesIO()
    with wave.open(out, "wb") as writer:
        writer.setnchannels(samples.shape[1])
        writer.setsampwidth(2)
        writer.setframerate(rate)
        writer.writeframes(pcm.tobytes())
    return out.getvalue()


def _decode_with_ffmpeg(path: Path) -> tuple[np.ndarray, int, str]:
    import imageio_ffmpeg
    import soundfile

    command = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-nostdin", "-i", str(path),
               "-map_metadata", "-1", "-vn", "-c:a", "pcm_f32le", "-f", "wav", "pipe:1"]
    try:
        result = subprocess.run(command, capture_output=True, check=False, timeout=FFMPEG_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise TimingFileError(f"{path}: ffmpeg did not finish decoding it in {FFMPEG_TIMEOUT_S} s; deliver WAV or FLAC") from None
    if result.returncode != 0 or not result.stdout:
        message = result.stderr.decode(errors="replace").strip().splitlines()
        raise TimingFileError(f"{path}: not an audio file assetgen can read ({message[-1] if message else 'no audio'}); "
                              "deliver WAV, FLAC, OGG or MP3")
    samples, rate = soundfile.read(io.BytesIO(result.stdout), dtype="float32", always_2d=True)
    return samples, rate, f"{path.suffix.lstrip('.').upper()} via ffmpeg, {rate} Hz, {samples.shape[1]} channels"
