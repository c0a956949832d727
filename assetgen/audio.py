"""A line's WAV → MP3 for glTF's KHR_audio_emitter (its draft accepts only audio/mpeg).

Encoded with imageio-ffmpeg's bundled ffmpeg (libmp3lame). The bit-exact flags and stripped metadata
keep the bytes a function of the samples alone, so re-bakes stay byte-identical.
"""
from __future__ import annotations

import subprocess

from .errors import AssetgenError

MP3_BITRATE = "96k"  # speech at 16–48 kHz: transparent enough for lip-sync review, ~12 kB/s


class AudioError(AssetgenError):
    """Audio could not be encoded."""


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
