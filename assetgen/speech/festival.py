"""The paper's speech component: English text → timed phones and audio from a Festival server (TCP).

Festival's server (``festival --server``, port 1314) reads Scheme expressions from the socket and
answers each with 3-byte keys: ``WV\\n`` (a waveform file follows), ``LP\\n`` (a printed Lisp value
follows), ``OK\\n`` (the expression is done) or ``ER\\n`` (it failed; the message goes to the server's
log, not to the client). Files end with the key ``ft_StUfF_key``; an occurrence of the key inside a
file is sent with an ``X`` stuffed before its last byte (speech_tools ``socket_send_file``). Every
connection gets a forked copy of the server, so the voice and parameters set here never leak into
other clients.

One connection sends three expressions (``_scheme_*`` below):

1. ``(list festival_version (voice.list))`` — the version for ``Utterance.backend_version`` and the
   voices to name when a voice fails to load;
2. select the voice, ``(Parameter.set 'Wavefiletype 'riff)``, divide the voice's own
   ``Duration_Stretch`` by the rate (kal_diphone sets 1.1, so rate 1.0 is the voice's natural pace) and
   return the voice and its phone set;
3. ``(utt.synth (Utterance Text "..."))``, then ``(utt.send.wave.client utt)`` (→ ``WV``) and the words
   and segments (name, end time, vowel/consonant, syllable stress, word) as the value (→ ``LP``).

Phones come from the voice's phone set (radio for the US voices, mrpa for the British ones), mapped
to plain IPA by ``PHONE_SETS``; ``pau``/``h#``/``brth``/``#`` are silence (''). Festival's diphone
synthesiser runs ~20-30 ms past the end of the last segment, so the final silence is stretched to the
audio's end: phones and audio then have the same duration. ``stressed`` marks vowels of lexically
stressed syllables, as the rules backend does.

A Festival server runs any Scheme its clients send: keep it on localhost (``FestivalServer`` does) or
behind a firewall.

``FestivalServer`` starts a private server on a free port for tests and local use.
"""
from __future__ import annotations

import io
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import time
import unicodedata
import wave
from dataclasses import dataclass
from pathlib import Path

from ..errors import SpeechError
from .markup import label_words, plain_markup
from .model import Phone, Utterance

_KEY = b"ft_StUfF_key"
_START_HINT = "start one with `festival --server` (Debian/Ubuntu: `sudo apt-get install festival`)"
_INSTALL_HINT = ("install Festival (Debian/Ubuntu: `sudo apt-get install festival`) "
                 "or point FestivalOptions at a running server")

# Festival phone names → plain IPA, per phone set. Syllabic consonants keep IPA's syllabic mark.
_RADIO = {
    "aa": "ɑ", "ae": "æ", "ah": "ʌ", "ao": "ɔ", "aw": "aʊ", "ax": "ə", "axr": "ɚ", "ay": "aɪ",
    "eh": "ɛ", "er": "ɝ", "ey": "eɪ", "ih": "ɪ", "iy": "i", "ow": "oʊ", "oy": "ɔɪ", "uh": "ʊ", "uw": "u",
    "el": "l̩", "em": "m̩", "en": "n̩",
    "b": "b", "ch": "tʃ", "d": "d", "dh": "ð", "dx": "ɾ", "f": "f", "g": "g", "hh": "h", "hv": "ɦ",
    "jh": "dʒ", "k": "k", "l": "l", "m": "m", "n": "n", "nx": "ɾ̃", "ng": "ŋ", "p": "p", "r": "ɹ", "s": "s",
    "sh": "ʃ", "t": "t", "th": "θ", "v": "v", "w": "w", "y": "j", "z": "z", "zh": "ʒ",
    "pau": "", "h#": "", "brth": "",
}
_MRPA = {
    "uh": "ʌ", "e": "ɛ", "a": "æ", "o": "ɒ", "i": "ɪ", "u": "ʊ", "ii": "i", "uu": "u", "oo": "ɔ", "aa": "ɑ",
    "@@": "ɜ", "ai": "aɪ", "ei": "eɪ", "oi": "ɔɪ", "au": "aʊ", "ou": "əʊ", "e@": "eə", "i@": "ɪə", "u@": "ʊə",
    "@": "ə",
    "p": "p", "t": "t", "k": "k", "b": "b", "d": "d", "g": "g", "s": "s", "z": "z", "sh": "ʃ", "zh": "ʒ",
    "f": "f", "v": "v", "th": "θ", "dh": "ð", "ch": "tʃ", "jh": "dʒ", "h": "h", "m": "m", "n": "n",
    "ng": "ŋ", "l": "l", "y": "j", "r": "ɹ", "w": "w",
    "#": "", "pau": "",
}
PHONE_SETS: dict[str, dict[str, str]] = {"radio": _RADIO, "mrpa": _MRPA}
"""Festival phone set name → {Festival phone: IPA}; every IPA value is a key of templates/phonemes/en-US.json."""

# Typographic punctuation Festival's English front end does not know, as the ASCII it does.
_ASCII_PUNCT = str.maketrans({"‘": "'", "’": "'", "‚": "'", "“": '"', "”": '"', "„": '"', "–": "-", "—": " - ",
                              "…": "...", "«": '"', "»": '"', "\u00a0": " "})
_VOICE_NAME = re.compile(r"[A-Za-z0-9_]+")
_QUICKACK = getattr(socket, "TCP_QUICKACK", None)  # Linux only; it resets itself, so it is set before each read


@dataclass(frozen=True)
class FestivalOptions:
    """Where the Festival server is and how it should speak.

    Parameters
    ----------
    host, port
        The server (``festival --server`` listens on 1314 by default).
    timeout_s
        Seconds to wait for the connection and for each reply before giving up.
    voice
        A Festival voice name such as ``"kal_diphone"`` or ``"cmu_us_slt_arctic_hts"``; None keeps the
        server's default voice.
    rate
        Speaking-rate factor (2.0 = twice as fast): the voice's ``Duration_Stretch`` is divided by it.
    """

    host: str = "127.0.0.1"
    port: int = 1314
    timeout_s: float = 30.0
    voice: str | None = None
    rate: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.port, int) or not 0 < self.port < 65536:
            raise SpeechError(f"Festival port must be an integer in 1..65535, not {self.port!r}")
        if not (isinstance(self.timeout_s, (int, float)) and self.timeout_s > 0):
            raise SpeechError(f"Festival timeout_s must be > 0 seconds, not {self.timeout_s!r}")
        if not (isinstance(self.rate, (int, float)) and math.isfinite(self.rate) and self.rate > 0):
            raise SpeechError(f"speaking rate must be a number > 0, not {self.rate!r}")
        if self.voice is not None and not _VOICE_NAME.fullmatch(self.voice):
            raise SpeechError(f"Festival voice name {self.voice!r} is not a plain name (letters, digits, _); "
                              "list the server's voices with (voice.list)")


# --- protocol ---------------------------------------------------------------------------------------

class Connection:
    """A buffered socket that reads Festival's 3-byte keys and key-stuffed files."""

    def __init__(self, sock: socket.socket, where: str) -> None:
        self._sock = sock
        self._where = where
        self._buf = bytearray()
        self._pos = 0

    def _fill(self) -> None:
        del self._buf[:self._pos]
        self._pos = 0
        # Festival writes key, file and OK in separate small writes; without quick ACKs each reply waits
        # for the client's delayed ACK (~40 ms): 100 ms per line measured, 14 ms with them.
        if _QUICKACK is not None and self._sock.family != socket.AF_UNIX:
            self._sock.setsockopt(socket.IPPROTO_TCP, _QUICKACK, 1)
        data = self._sock.recv(1 << 16)
        if not data:
            raise SpeechError(f"Festival server at {self._where} closed the connection mid-reply (its client process "
                              "probably crashed on this input); see the server's log, and check the text has words")
        self._buf += data

    def send(self, expression: str) -> None:
        self._sock.sendall(expression.encode("ascii") + b"\n")

    def exact(self, n: int) -> bytes:
        while len(self._buf) - self._pos < n:
            self._fill()
        out = bytes(self._buf[self._pos:self._pos + n])
        self._pos += n
        return out

    def stuffed_file(self) -> bytes:
        """Bytes up to the end key, un-stuffed exactly as speech_tools' ``socket_receive_file`` does.

        Its matcher does not re-examine a byte that broke a partial match; the sender's matcher behaves
        the same, so mirroring it (not a "correct" substring search) is what decodes the stream.
        """
        out = bytearray()
        key, last = _KEY, len(_KEY) - 1
        while True:
            start = self._buf.find(key[:1], self._pos)  # at k == 0 only a key's first byte matters
            if start < 0:
                out += self._buf[self._pos:]
                self._pos = len(self._buf)
                self._fill()
                continue
            out += self._buf[self._pos:start]
            self._pos = start
            k = 0
            while True:
                if self._pos >= len(self._buf):
                    self._fill()
                c = self._buf[self._pos]
                self._pos += 1
                if c == key[k]:
                    k += 1
                    if k == len(key):
                        return bytes(out)
                elif c == ord("X") and k == last:
                    out += key[:k]  # the key's prefix was data; drop the stuffed X
                    break
                else:
                    out += key[:k]
                    out.append(c)
                    break

    def evaluate(self, expression: str, what: str) -> tuple[bytes | None, str]:
        """Send one expression; return (waveform file or None, printed value) once the server says OK."""
        self.send(expression)
        waveform, value = None, "nil"
        while True:
            reply = self.exact(3)
            if reply == b"WV\n":
                waveform = self.stuffed_file()
            elif reply == b"LP\n":
                value = self.stuffed_file().decode("latin-1")
            elif reply == b"OK\n":
                return waveform, value
            elif reply == b"ER\n":
                raise SpeechError(f"Festival server at {self._where} failed to {what} (ER); its log says why")
            else:
                raise SpeechError(f"Festival server at {self._where} sent {reply!r}, not WV/LP/OK/ER: is it a "
                                  f"Festival server? {_START_HINT}")


def _parse_sexpr(text: str) -> object:
    """A printed SIOD value → nested lists of str (strings and symbols), int and float; nil → []."""
    tokens = re.findall(r'"(?:[^"\\]|\\.)*"|[()]|[^\s()"]+', text)
    pos = 0

    def atom(tok: str) -> object:
        if tok.startswith('"'):
            return re.sub(r"\\(.)", r"\1", tok[1:-1])
        if tok == "nil":
            return []
        try:
            return int(tok)
        except ValueError:
            pass
        try:
            return float(tok)
        except ValueError:
            return tok

    def value() -> object:
        nonlocal pos
        if pos >= len(tokens):
            raise SpeechError(f"Festival sent a truncated Lisp value: {text[:200]!r}")
        tok = tokens[pos]
        pos += 1
        if tok == "(":
            items = []
            while pos < len(tokens) and tokens[pos] != ")":
                items.append(value())
            pos += 1
            return items
        return atom(tok)

    return value()


def _scheme_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _scheme_setup(options: FestivalOptions) -> str:
    voice = f"(voice_{options.voice}) " if options.voice else ""
    return (f"(begin {voice}(Parameter.set 'Wavefiletype 'riff) "
            f"(Parameter.set 'Duration_Stretch (/ (if (Parameter.get 'Duration_Stretch) "
            f"(Parameter.get 'Duration_Stretch) 1.0) {float(options.rate)!r})) "
            f"(list current-voice (cadr (assoc 'name (PhoneSet.description '(name))))))")


def _scheme_synthesis(text: str) -> str:
    return (f"(let ((utt (utt.synth (Utterance Text {_scheme_string(text)})))) "
            f"(utt.send.wave.client utt) "
            f"(list (mapcar item.name (utt.relation.items utt 'Word)) "
            f"(mapcar (lambda (s) (list (item.name s) (item.feat s \"end\") (item.feat s \"ph_vc\") "
            f"(item.feat s \"R:SylStructure.parent.stress\") (item.feat s \"R:SylStructure.parent.parent.name\"))) "
            f"(utt.relation.items utt 'Segment))))")


# --- text and results ---------------------------------------------------------------------------------

def _ascii_text(text: str) -> tuple[str, list[str]]:
    """Festival's English front end reads bytes as ASCII: fold accents (naïve → naive), drop the rest."""
    folded = unicodedata.normalize("NFKD", text.translate(_ASCII_PUNCT))
    out, dropped = [], []
    for ch in folded:
        if unicodedata.combining(ch):
            continue
        if ch.isascii():
            out.append(" " if ch in "\r\n\t" or not ch.isprintable() else ch)
        else:
            out.append(" ")
            dropped.append(ch)
    warnings = [f"skipped {ch!r} ({unicodedata.name(ch, 'unknown character').lower()}): Festival reads ASCII only"
                for ch in dict.fromkeys(dropped)]
    return "".join(out), warnings


def _read_wav(data: bytes, where: str) -> tuple[int, float]:
    """(sample rate, duration in s) of a 16-bit PCM RIFF file."""
    try:
        with wave.open(io.BytesIO(data)) as w:
            rate, frames, width = w.getframerate(), w.getnframes(), w.getsampwidth()
    except (wave.Error, EOFError) as exc:
        raise SpeechError(f"Festival server at {where} sent audio that is not a RIFF WAV ({exc}); "
                          "it may not support (Parameter.set 'Wavefiletype 'riff)") from exc
    if width != 2:
        raise SpeechError(f"Festival server at {where} sent {8 * width}-bit audio; assetgen needs 16-bit PCM")
    return rate, frames / rate


def _phones(segments: list, phone_set: str, voice: str) -> tuple[list[Phone], list[str]]:
    """Festival segments (name, end, vc, stress, word) → contiguous phones from 0, silences merged."""
    table = PHONE_SETS.get(phone_set, _RADIO)
    phones: list[Phone] = []
    warnings: list[str] = []
    clock = 0.0
    for name, end, vc, stress, word in segments:
        name = str(name)
        if name not in table:
            known = ", ".join(sorted(PHONE_SETS))
            raise SpeechError(f"Festival voice {voice} (phone set {phone_set}) produced phone {name!r}, which assetgen "
                              f"cannot map to IPA; use a voice with one of the phone sets {known}")
        ipa, end = table[name], float(end)
        if end <= clock:
            warnings.append(f"dropped zero-length phone {name!r} at {clock:.3f} s")
            continue
        if ipa == "" and phones and phones[-1].ipa == "":
            phones[-1] = Phone("", phones[-1].start, end)
        elif ipa == "":
            phones.append(Phone("", clock, end))
        else:
            stressed = vc == "+" and isinstance(stress, (int, float)) and stress > 0
            phones.append(Phone(ipa, clock, end, stressed=stressed, word=word if isinstance(word, str) else ""))
        clock = end
    return phones, warnings


def synthesize(text: str, options: FestivalOptions = FestivalOptions()) -> Utterance:
    """Speak ``text`` on a Festival server; return its timed phones and the RIFF audio.

    Parameters
    ----------
    text
        One line of English (non-ASCII letters are folded to ASCII; other symbols are skipped with a warning).
    options
        Server address, timeout, voice and speaking rate.

    Returns
    -------
    Utterance
        Phones in IPA from t = 0 (leading and trailing silence included, contiguous, the last one ending
        with the audio), the words Festival found, ``audio`` as 16-bit PCM WAV bytes at ``sample_rate``,
        ``backend="festival"`` and ``backend_version`` as ``"<festival version> (<voice>)"``.

    Raises
    ------
    SpeechError
        If the text has nothing to say, the server cannot be reached or times out (the message names
        host:port and how to start a server), the voice fails to load, or the server returns an error.
    """
    where = f"{options.host}:{options.port}"
    clean, warnings = _ascii_text(text)
    if not any(ch.isalnum() for ch in clean):
        # Festival's client process crashes on an utterance with no words, so never send one.
        raise SpeechError(f"no speakable text in {text[:60]!r}; give the line some words")
    try:
        sock = socket.create_connection((options.host, options.port), timeout=options.timeout_s)
    except ConnectionRefusedError as exc:
        raise SpeechError(f"no Festival server at {where} (connection refused); {_START_HINT}, "
                          "or set the host and port of a running one") from exc
    except (socket.timeout, TimeoutError) as exc:
        raise SpeechError(f"Festival server at {where} did not accept a connection within {options.timeout_s} s; "
                          f"check the host and port, or {_START_HINT}") from exc
    except OSError as exc:
        raise SpeechError(f"cannot connect to a Festival server at {where} ({exc}); {_START_HINT}") from exc
    try:
        with sock:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            conn = Connection(sock, where)
            _, info = conn.evaluate("(list festival_version (voice.list))", "report its version")
            version, voices = _parse_sexpr(info)
            try:
                _, setup = conn.evaluate(_scheme_setup(options), f"select voice {options.voice or '(default)'}")
            except SpeechError as exc:
                raise SpeechError(f"{exc}. Voices it knows: {', '.join(map(str, voices)) or 'none'}") from exc
            voice, phone_set = (str(v) for v in _parse_sexpr(setup))
            audio, value = conn.evaluate(_scheme_synthesis(clean), f"synthesize {clean[:60]!r}")
    except (socket.timeout, TimeoutError) as exc:
        raise SpeechError(f"Festival server at {where} did not answer within {options.timeout_s} s; raise "
                          "FestivalOptions.timeout_s for long lines, or check the server") from exc
    except OSError as exc:
        raise SpeechError(f"lost the connection to the Festival server at {where} ({exc}); {_START_HINT}") from exc
    if audio is None:
        raise SpeechError(f"Festival server at {where} returned no audio for {clean[:60]!r}; check its log")
    words, segments = _parse_sexpr(value)
    phones, more = _phones(segments, phone_set, voice)
    warnings += more
    sample_rate, audio_s = _read_wav(audio, where)
    if not phones:
        raise SpeechError(f"Festival server at {where} returned no phones for {clean[:60]!r}; check its log")
    gap_s = audio_s - phones[-1].end
    if abs(gap_s) > 0.1:
        warnings.append(f"Festival's segments end at {phones[-1].end:.3f} s but its audio lasts {audio_s:.3f} s")
    if gap_s > 0:  # the synthesiser's last diphone outlasts the last segment: that tail is silence
        last = phones[-1]
        phones[-1:] = [Phone("", last.start, audio_s)] if last.ipa == "" else [last, Phone("", last.end, audio_s)]
    version = str(version).split(":")[0]
    phones = label_words(tuple(phones), plain_markup(text).words)  # a word Festival spelled out (a number) stays -1
    return Utterance(text=text, phones=phones, words=tuple(str(w) for w in words), audio=audio,
                     sample_rate=sample_rate, backend="festival", backend_version=f"{version} ({voice})",
                     warnings=tuple(warnings))


# --- a private server -----------------------------------------------------------------------------------

def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FestivalServer:
    """``festival --server`` on a free local port, for tests and local use; a context manager.

    Festival binds its port on every interface (the address is hard-coded in its server), so the init
    file sets ``server_access_list`` to 127.0.0.1/localhost: other hosts are refused at accept.

    Parameters
    ----------
    port
        The port to use; None picks a free one.
    executable
        The ``festival`` program.
    start_timeout_s
        Seconds to wait for the server to accept connections.

    Examples
    --------
    >>> with FestivalServer() as server:                        # doctest: +SKIP
    ...     utterance = synthesize("Hello there.", server.options())
    """

    def __init__(self, port: int | None = None, executable: str = "festival", start_timeout_s: float = 15.0) -> None:
        self.host = "127.0.0.1"
        self.port = port
        self.executable = executable
        self.start_timeout_s = start_timeout_s
        self._process: subprocess.Popen | None = None
        self._dir: tempfile.TemporaryDirectory | None = None

    def options(self, **overrides: object) -> FestivalOptions:
        """FestivalOptions pointing at this server (other fields from ``overrides``)."""
        return FestivalOptions(host=self.host, port=self.port, **overrides)

    @property
    def log(self) -> str:
        """What the server has printed so far (its log goes to stdout)."""
        if self._dir is None:
            return ""
        path = Path(self._dir.name) / "server.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def start(self) -> "FestivalServer":
        program = shutil.which(self.executable)
        if program is None:
            raise SpeechError(f"cannot start a Festival server: {self.executable!r} is not on PATH; {_INSTALL_HINT}")
        fixed_port = self.port
        for _attempt in range(3):  # a picked free port can be taken before festival binds it
            self.port = fixed_port or _free_port()
            self._dir = tempfile.TemporaryDirectory(prefix="assetgen-festival-")
            init = Path(self._dir.name) / "server_init.scm"
            init.write_text(f"(set! server_port {self.port})\n"
                            "(set! server_access_list '(\"127\\\\.0\\\\.0\\\\.1\" \"localhost\"))\n"
                            "(set! server_passwd nil)\n"
                            "(eval (list voice_default))\n", encoding="ascii")  # load once, forks inherit it
            with open(Path(self._dir.name) / "server.log", "wb") as log:
                self._process = subprocess.Popen([program, "--server", str(init)], stdin=subprocess.DEVNULL,
                                                 stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
            if self._wait_until_ready():
                return self
            log_text = self.log
            self.stop()
            if fixed_port or "bind failed" not in log_text:
                break
        raise SpeechError(f"Festival server on {self.host}:{self.port} did not start within {self.start_timeout_s} s; "
                          f"its output: {log_text.strip()[-400:] or '(none)'}; try `festival --server` by hand")

    def _wait_until_ready(self) -> bool:
        deadline = time.monotonic() + self.start_timeout_s
        marker = f"started on port {self.port}"
        while time.monotonic() < deadline:
            if self._process.poll() is not None:
                return False
            if marker in self.log:  # ours, not another program that took the port
                try:
                    with socket.create_connection((self.host, self.port), timeout=1.0):
                        return True
                except OSError:
                    pass
            time.sleep(0.02)
        return False

    def stop(self) -> None:
        """Terminate the server and the clients it forked (its own process group), then kill if needed."""
        process, self._process = self._process, None
        if process is not None and process.poll() is None:
            for sig, wait_s in ((signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
                try:
                    os.killpg(process.pid, sig)  # the group start_new_session made for this server
                except ProcessLookupError:
                    break
                try:
                    process.wait(timeout=wait_s)
                    break
                except subprocess.TimeoutExpired:
                    continue
        if process is not None:
            try:
                process.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                pass
        if self._dir is not None:
            self._dir.cleanup()
            self._dir = None

    def __enter__(self) -> "FestivalServer":
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()
