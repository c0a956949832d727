"""One exception tree. The CLI prints any ``AssetgenError`` as a message; anything else is a bug."""


class AssetgenError(Exception):
    """Base of every user-facing failure: the message names the input and says what to do."""


class SchemaError(AssetgenError):
    """A user file (binding, manifest, preset, script) does not match its JSON schema."""


class UnsupportedFormatError(AssetgenError):
    """No reader or writer is registered for a file's suffix, or a file uses an unsupported feature."""


class HeadImportError(AssetgenError):
    """A head file cannot be read into a HeadRig: missing data, bad topology, NaN, duplicate names."""


class BindingError(AssetgenError):
    """Blendshape names cannot be bound to the 15 visemes."""


class BasisError(AssetgenError):
    """A PCA basis cannot be computed, loaded or applied."""


class InfeasibleTrajectoryError(AssetgenError):
    """The acceleration bound and the range constraints cannot both hold (paper §5, "fighting")."""


class SolverUnavailableError(AssetgenError):
    """A solver asked for by name is not installed or not built here."""


class ProblemError(AssetgenError):
    """A trajectory problem (targets, ranges, γ) is malformed."""


class SpeechError(AssetgenError):
    """Text cannot be turned into phones, or a speech engine failed."""


class TimingFileError(AssetgenError):
    """A timing file (TextGrid, labels, Rhubarb, ...) is malformed; the message names file and line."""


class AudioError(AssetgenError):
    """Audio could not be encoded."""


class ExportError(AssetgenError):
    """An export request is malformed (unknown format, basis, interpolation)."""


class LodError(AssetgenError):
    """Level-of-detail options are invalid (ratios, weights, vertex indices) or the head has no triangles."""


class BatchError(AssetgenError):
    """A bake cannot start: the output folder is locked or a path leaves the script's folder."""


class ValidationToolError(AssetgenError):
    """A validator that is installed failed to run (crashed, timed out, printed no report)."""


class AlignmentError(SpeechError):
    """A recording cannot be aligned to its line (silent, too short, unreadable, or another sentence)."""


class OutputError(AssetgenError):
    """An output file or folder cannot be written."""


class PreviewError(AssetgenError):
    """A preview cannot be made: a missing or malformed report, no head, an unwritable output folder."""


class PinError(AssetgenError):
    """A pin names a moment the line does not have (a word, a phone, a time outside it) or is malformed."""


class MarkupError(SpeechError):
    """A line's markup (the SSML subset: speak, emphasis, break, prosody) is malformed or asks for what is not supported."""


class EditsError(AssetgenError):
    """Edits cannot be captured: a file without a weights animation, a baseline without its report."""


class ReviewError(AssetgenError):
    """A review page cannot be made or served: a folder that is not a bake, a damaged manifest or marks file."""
