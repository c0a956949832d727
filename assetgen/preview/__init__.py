"""Look at a baked line: its curves (Figs. 7–8), its faces per phone (Fig. 6) and an MP4 with its audio.

A line is read back from its ``ID.report.json`` (``line``), the head is posed by the same channel
weights the exported asset plays (``line.Animation``), and three writers turn it into files:
``plot`` (``ID.curves.png``), ``sheet`` (``ID.sheet.png``) and ``video`` (``ID.mp4``). ``run`` ties
them together for a report, a line folder or a baked dialogue script.
"""
from ..errors import PreviewError
from .line import Setting
from .run import PreviewOptions, PreviewResult, preview

__all__ = ["PreviewError", "PreviewOptions", "PreviewResult", "Setting", "preview"]
