"""How a bake reports progress: a live bar on a terminal, plain log lines otherwise, or nothing."""
from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Silent. A bake calls ``start`` once, ``line`` per finished line, ``finish`` at the end."""

    def start(self, pending: int, total: int) -> None:
        pass

    def line(self, done: int, entry: dict) -> None:
        pass

    def finish(self) -> None:
        pass


class LogProgress(Progress):
    """One plain line per event, for logs and pipes."""

    def __init__(self, stream: TextIO = sys.stderr):
        self.stream, self.pending = stream, 0

    def start(self, pending: int, total: int) -> None:
        self.pending = pending
        print(f"{total} lines: {pending} to bake, {total - pending} unchanged", file=self.stream, flush=True)

    def line(self, done: int, entry: dict) -> None:
        state = "baked" if entry["status"] == "baked" else f"FAILED: {entry['error']}"
        print(f"[{done}/{self.pending}] {entry['id']} {state}", file=self.stream, flush=True)
        for warning in entry.get("warnings", []):
            print(f"  warning: {warning}", file=self.stream, flush=True)


class BarProgress(Progress):
    """A rich progress bar (lines done/total, lines per second, ETA); failures are printed above it."""

    def __init__(self, stream: TextIO = sys.stderr):
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            TextColumn,
            TimeRemainingColumn,
        )
        from rich.progress import Progress as Bar

        self.console = Console(file=stream)
        self.bar = Bar(TextColumn("baking"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]}"),
                       TimeRemainingColumn(), console=self.console, transient=False)
        self.task = None

    def start(self, pending: int, total: int) -> None:
        self.console.print(f"{total} lines: {pending} to bake, {total - pending} unchanged", highlight=False)
        self.bar.start()
        self.task = self.bar.add_task("bake", total=pending, rate="")
        self.started = time.perf_counter()

    def line(self, done: int, entry: dict) -> None:
        if entry["status"] != "baked":
            self.console.print(f"[red]failed[/red] {entry['id']}: {entry['error']}", markup=True, highlight=False)
        for warning in entry.get("warnings", []):
            self.console.print(f"[yellow]warning[/yellow] {warning}", markup=True, highlight=False)
        elapsed = time.perf_counter() - self.started
        self.bar.update(self.task, completed=done, rate=f"{done / elapsed:.1f} lines/s" if elapsed > 0 else "")

    def finish(self) -> None:
        self.bar.stop()


def for_terminal(quiet: bool, stream: TextIO = sys.stderr) -> Progress:
    """The bar on a terminal, log lines when redirected, nothing when quiet."""
    if quiet:
        return Progress()
    return BarProgress(stream) if stream.isatty() else LogProgress(stream)
