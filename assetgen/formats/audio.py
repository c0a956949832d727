"""A line's audio as the assets carry it: padded to the animation's timeline, and as MP3.

- ``padded``: the curves start with a rest before the first phone (and end with one), so the WAV gets the
  same silence at both ends. Every consumer then starts sound and animation together at time 0, which
  is all most of them can do (KHR_audio_emitter has no start offset; Blender and engines start at 0).
- ``encode_mp3``: for glTF's KHR_audio_emitter (its draft accepts only audio/mpeg), with
  imageio-ffmpeg's bundled ffmpeg (libmp3lame). The bit-exact flags and stripped metadata keep the
  bytes a function of the samples alone, so re-bakes stay byte-identical.
"""
from __future__ import annotations

import io
import subprocess
import wave

from ..errors import AudioError

MP3_BITRATE = "96k"  # speech at 16–48 kHz: transparent enough for lip-sync review, ~12 kB/s


def padded(wav: bytes, before_s: float, total_s: float, source: str) -> bytes:
    """16-bit PCM WAV bytes with ``before_s`` of silence in front and silence after, to ``total_s`` long."""
    try:
        with wave.open(io.BytesIO(wav)) as reader:
            params = reader.getparams()
            data = reader.readframes(reader.getnframes())
    except (wave.Error, EOFError) as error:
        raise AudioError(f"{source}: not a PCM WAV file ({error}); convert it to 16-bit PCM WAV") from None
    frame = params.sampwidth * params.nchannels
    before = int(round(before_s * params.framerate))
    after = max(int(round(total_s * params.framerate)) - before - len(data) // frame, 0)
    out = io.BytesIO()
    with wave.open(out, "wb") as writer:
        writer.setparams(params)
        writer.writeframes(b"\0" * (before * frame) + data + b"\0" * (after * frame))
    return out.getvalue()


def encode_mp3(wav: bytes, source: str) -> bytes:
    """MP3 bytes of a WAV file's bytes; ``source`` names the audio in error messages."""
    import imageio_ffmpeg

    command = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-nostdin",
               "-f", "wav", "-i", "pipe:0", "-map_metadata", "-1", "-fflags", "+bitexact", "-flags:a", "+bitexact",
               "-codec:a", "libmp3lame", "-b:a", MP3_BITRATE, "-id3v2_version", "0", "-f", "mp3", "pipe:1"]
    result = subprocess.run(command, input=wav, capture_output=True, check=False)
    if result.returncode != 0 or not result.stdout:
        message = result.stderr.decode(errors="replace").strip().splitlines()
        raise AudioError(f"{source}: could not encode MP3 ({message[-1] if message else 'no output'}); "
                         "check that the audio is a valid WAV file, or bake without mp3")
    return result.stdout
