"""The ``assetgen`` command: each subcommand parses flags, calls one library function and prints."""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from . import __version__
from .blas import one_blas_thread
from .errors import AssetgenError
from .formats import read_head, supported
from .head.basis import BasisOptions, compute_basis
from .head.binding import require_complete, resolve_binding
from .head.summary import basis_report, head_report
from .line.options import BASES, FORMATS, INTERPOLATIONS, ExportOptions
from .speech import BACKENDS
from .targets.pins import load_pins

LINE = ExportOptions()  # the defaults of a line's settings, shown by the flags


def _print_json(document: dict) -> None:
    print(json.dumps(document, indent=2, ensure_ascii=False))


def _load(args: argparse.Namespace):
    head = read_head(args.head, mesh=args.mesh)
    return head, resolve_binding(head, args.binding)


def cmd_inspect(args: argparse.Namespace) -> int:
    head, bound = _load(args)
    report = head_report(head, bound)
    if args.json:
        _print_json(report)
        return 0
    print(f"{report['source']}: mesh '{report['mesh']}', {report['vertices']} vertices, {report['faces']} triangles, "
          f"{len(report['shapes'])} shapes, {report['units']['meters_per_unit']:g} m/unit, {report['units']['up_axis']} up")
    for s in report["shapes"]:
        weights = ", ".join(f"{ib['weight']:.4g}" for ib in s["inbetweens"])
        extra = f"  in-betweens at {weights}" if weights else ""
        print(f"  {s['name']:<28} {s['moved_vertices']:>7} moved  max {s['max_displacement_m'] * 1000:8.3f} mm{extra}")
    visemes = report["visemes"]
    if not visemes["missing"]:
        print(f"binding '{visemes['binding']}': all 15 visemes bound")
    elif len(visemes["bound"]) <= 1:
        print("binding: no shipped binding matches these shape names; write one and pass --binding FILE")
    else:
        print(f"binding '{visemes['binding']}': missing {', '.join(visemes['missing'])}")
    if report["expressions"]["channels"]:
        print(f"expressions '{report['expressions']['binding']}': {len(report['expressions']['channels'])} channels bound "
              f"({', '.join(report['expressions']['channels'])})")
    for note in report["notes"]:
        print(f"note: {note}")
    return 0


def cmd_basis(args: argparse.Namespace) -> int:
    head, bound = _load(args)
    require_complete(bound, head, tried_auto=args.binding is None)
    basis = compute_basis(head, bound, BasisOptions(components=args.components))
    if args.out:
        basis.save(args.out)
    report = basis_report(basis)
    if args.json:
        _print_json(report)
        return 0
    ratios = report["explained_variance_ratio"]
    print(f"{basis.components} components (binding '{basis.binding}'), explained variance "
          f"{' '.join(f'{r:.3f}' for r in ratios)} (total {sum(ratios):.4f})")
    for name, v in report["visemes"].items():
        print(f"  {name:<8} max error {v['max_error'] * 1000:8.4f} mm ({v['max_error_relative']:.2e} of head size)")
    if args.out:
        print(f"wrote {args.out}")
    return 0


def cmd_sample_head(args: argparse.Namespace) -> int:
    from .sample.files import write_sample_head

    for path in write_sample_head(Path(args.out), name=args.name, sheet=not args.no_sheet):
        print(f"wrote {path}")
    return 0


def cmd_solve(args: argparse.Namespace) -> int:
    from .trajectory.problems_file import load_problems, solve_problems

    result = solve_problems(load_problems(args.problems), solver=args.solver)
    if args.json:
        _print_json(result)
        return 0
    for problem in result["problems"]:
        for i, c in enumerate(problem["components"]):
            policy = "" if c["policy_applied"] == "none" else f"  {c['policy_applied']} ({c['relaxation']:.4g})"
            print(f"{problem['id']}[{i}]: {c['status']} via {c['solver']}, γ {c['gamma_used']:.6g}, max|S″| {c['max_abs_accel']:.6g}, "
                  f"max range violation {c['max_range_violation']:.3g}, objective {c['objective']:.6g}{policy}")
    print(f"solved in {result['solve_ms']:.2f} ms")
    return 0


def cmd_paper_figures(args: argparse.Namespace) -> int:
    import json as _json

    from .research.paper import paper_figures

    written = paper_figures(args.out)
    for path in written:
        print(f"wrote {path}")
    for regime in _json.loads(written[-1].read_text())["regimes"]:
        print(f"  {regime['name']:<15} γ {regime['gamma']:6g}/s² (paper {regime['gamma_paper']:g}), rate {regime['rate']:g}: "
              f"{'feasible' if regime['feasible'] else 'infeasible → ' + regime['policy_applied']}, "
              f"max target error {regime['max_target_error']:.3f}, max range violation {regime['max_range_violation']:.3f}")
    return 0


def cmd_phonemes(args: argparse.Namespace) -> int:
    from .atomic import write_bytes
    from .errors import SpeechError
    from .speech import synthesize
    from .targets.keys import PhonemeMap, utterance_json

    phoneme_map = PhonemeMap.load(args.lang)
    if args.align and not args.text:
        raise SpeechError(f"--align {args.align}: give the line's TEXT too; the recording is aligned to it")
    if args.align or args.timing:
        from .speech.recorded import given_utterance

        utterances = [given_utterance(args.text, args.align, args.timing, args.lang, args.format)]
    elif args.lines:
        try:
            texts = [t for t in args.lines.read_text(encoding="utf-8").splitlines() if t.strip()]
        except (OSError, UnicodeDecodeError) as error:
            raise SpeechError(f"{args.lines}: cannot read as UTF-8 text ({error})") from None
        utterances = [synthesize(t, args.backend, args.lang, args.rate) for t in texts]
    elif args.text:
        utterances = [synthesize(args.text, args.backend, args.lang, args.rate)]
    else:
        raise SpeechError("give a TEXT, --lines FILE or --timing FILE")
    audio = None
    if args.wav:
        if utterances[0].audio is None:
            raise SpeechError(f"backend '{utterances[0].backend}' makes no audio; use --backend espeak or festival for --wav")
        audio = str(write_bytes(args.wav, utterances[0].audio))
    documents = [utterance_json(u, phoneme_map, audio if k == 0 else None) for k, u in enumerate(utterances)]
    for u in utterances:
        for warning in u.warnings:
            print(f"assetgen: warning: {warning}", file=sys.stderr)
    if args.json or args.lines:
        _print_json(documents if args.lines else documents[0])
        return 0
    for document, utterance in zip(documents, utterances):
        aligned = utterance.alignment
        how = f"aligned to {args.align}, confidence {aligned['confidence']:.2f}" if aligned else document["backend"]
        print(f"{document['text']!r}: {document['duration']:.3f} s, {len(document['phones'])} phones ({how})")
        print("  " + " ".join(f"{p['ipa'] or '|'}" for p in document["phones"]))
        print("  " + " ".join(p["viseme"] for p in document["phones"]))
        for k, fit in enumerate((aligned or {}).get("sentences", [])):
            doubt = "  LOW" if fit["low_confidence"] else ""
            print(f"  sentence {k + 1}: {fit['start']:.2f}-{fit['end']:.2f} s, confidence {fit['confidence']:.2f}{doubt}  {fit['text'][:60]!r}")
    return 0


def _lod_ratios(text: str | None) -> tuple[float, ...]:
    from .errors import LodError

    if not text:
        return ()
    try:
        return tuple(float(r) for r in text.split(",") if r.strip())
    except ValueError:
        raise LodError(f"--lods {text}: give vertex fractions separated by commas, e.g. --lods 1.0,0.5,0.25") from None


def _gestures(text: str | None):
    """``--gestures`` (the defaults) or ``--gestures '{"gaze": true, "seed": 3}'``."""
    from .errors import ExportError
    from .gestures.options import gesture_options

    if text is None:
        return None
    try:
        value = True if text == "" else json.loads(text)
    except json.JSONDecodeError as error:
        raise ExportError(f"--gestures {text}: not JSON ({error.msg}); give --gestures alone, or e.g. --gestures '{{\"gaze\": true}}'") from None
    return gesture_options(value, "--gestures")


def _emotion(text: str | None) -> tuple:
    """``--emotion happy``, ``--emotion sad:0.6`` or the JSON of a script's ``emotion:`` (an object or a list)."""
    from .errors import ExportError
    from .gestures.emotion import emotion_settings

    if text is None:
        return ()
    if text.lstrip()[:1] in "{[":
        try:
            value = json.loads(text)
        except json.JSONDecodeError as error:
            raise ExportError(f"--emotion {text}: not JSON ({error.msg}); give NAME[:AMOUNT] or a JSON object") from None
    else:
        name, _, amount = text.partition(":")
        try:
            value = {"name": name, **({"amount": float(amount)} if amount else {})}
        except ValueError:
            raise ExportError(f"--emotion {text}: the amount '{amount}' is not a number; give e.g. --emotion happy:0.6") from None
    return emotion_settings(value, "--emotion")


def cmd_export(args: argparse.Namespace) -> int:
    from .line.export import export_line
    from .line.targets import resolved

    given = {"formats": tuple(f.strip() for f in args.formats.split(",") if f.strip()) if args.formats is not None else None,
             "interpolation": args.interpolation, "fps": args.fps, "gltf_compression": args.gltf_compression, "textures": args.textures}
    chosen = resolved(args.target, given, {field: getattr(LINE, field) for field in given})  # explicit flags over the preset
    options = ExportOptions(formats=tuple(chosen["formats"]), basis=args.basis, interpolation=chosen["interpolation"],
                            fps=chosen["fps"], gltf_compression=chosen["gltf_compression"], textures=chosen["textures"],
                            backend=args.backend, language=args.lang,
                            style=args.style, rate=args.rate, binding=str(args.binding) if args.binding else None,
                            mp3=args.mp3, lods=_lod_ratios(args.lods), solver=args.solver, mesh=args.mesh,
                            pins=load_pins(args.pins) if args.pins else (), edits=str(args.edits) if args.edits else None,
                            intensity=args.intensity, lag_ms=args.lag_ms, seal=not args.no_seal,
                            gestures=_gestures(args.gestures), emotion=_emotion(args.emotion), captions=_captions(args.captions))
    from .speech.recorded import given_utterance

    utterance = given_utterance(args.text, args.audio, args.timing, args.lang)  # None: synthesized from the text
    report = export_line(args.text, args.head, args.out, args.id, options, utterance=utterance)
    for warning in report["warnings"]:
        print(f"assetgen: warning: {warning}", file=sys.stderr)
    for output in report["outputs"].values():
        print(f"wrote {Path(args.out) / output['path']}")
    print(f"wrote {Path(args.out) / (args.id + '.report.json')}: {report['duration']:.3f} s, {len(report['channels'])} channels "
          f"({report['basis']}), max deviation {report['max_deviation_m'] * 1000:.2f} mm "
          + ("(the basis's own error)" if report["basis"] == "visemes" else ""))
    print(_solve_summary(report))
    for line in _directions_summary(report):
        print(line)
    if report.get("gestures"):
        kinds = [g["kind"] for g in report["gestures"]["gestures"]]
        counts = ", ".join(f"{kinds.count(k)} {label}" for k, label in (("blink", "blinks"), ("brow", "brow raises"),
                                                                         ("nod", "nods"), ("gaze", "saccades")) if kinds.count(k))
        turned = report["gestures"]["head"]
        print(f"gestures: {counts or 'none'}" + (f"; the head turns at {turned}" if turned else ""))
    return 0


def _solve_summary(report: dict) -> str:
    """One line: who solved, and what was relaxed (once for the viseme channels' joint solve, else per PC)."""
    solves = report["solve"]
    solvers = ", ".join(sorted({s["solver"] for s in solves}))
    unit = {"relax-acceleration": "× γ", "relax-ranges": " half-widths", "soft": " total slack"}
    if report["basis"] == "visemes":
        joint = solves[0]
        if joint["policy_applied"] == "none":
            return f"solved jointly by {solvers}; every constraint met as asked"
        if joint["policy_applied"] == "directions":
            return f"solved jointly by {solvers}; {joint['notes'][0]}"
        return f"solved jointly by {solvers}; relaxed on every PC: {joint['policy_applied']} {joint['relaxation']:.3g}{unit[joint['policy_applied']]}"
    relaxed = [f"PC {j} {s['policy_applied']} {s['relaxation']:.3g}{unit[s['policy_applied']]}" for j, s in enumerate(solves)
               if s["policy_applied"] != "none"]
    return f"solved by {solvers}" + (f"; relaxed: {', '.join(relaxed)}" if relaxed else "; every constraint met as asked")


def _directions_summary(report: dict) -> list[str]:
    """One line per direction that did not hold as asked, and one for the seals."""
    lines = []
    seals = [d for d in report["directions"] if d["kind"] == "seal"]
    if seals:
        worst = max(d["gap_mm"] for d in seals)
        lines.append(f"{sum(d['held'] for d in seals)} of {len(seals)} /p b m/ sealed (worst gap {worst:.2f} mm, "
                     f"limit {seals[0]['limit_mm']:g} mm)")
    for d in report["directions"]:
        if not d["held"] and d["kind"] != "seal":
            lines.append(f"{d.get('label', d['kind'])} did not hold ({d.get('relaxed', [''])[0]})")
    return lines


def cmd_validate(args: argparse.Namespace) -> int:
    from .validate import validate_files

    reports = validate_files(args.files)
    if args.json:
        _print_json({"files": [r.to_json() for r in reports]})
    else:
        for report in reports:
            print(f"{report.path}: {len(report.errors)} errors, {len(report.warnings)} warnings ({report.format})")
            for issue in report.issues:
                print(f"  {issue.severity:<7} {issue.code}: {issue.message}" + (f" [{issue.where}]" if issue.where else ""))
    return 1 if any(r.errors for r in reports) else 0


def _pairs(given: list[str] | None, flag: str, form: str) -> tuple[tuple[str, str], ...]:
    from .errors import BatchError

    out = []
    for item in given or ():
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise BatchError(f"{flag} {item}: write {form}")
        out.append((name.strip(), value.strip()))
    return tuple(out)


def _captions(given: str | None) -> tuple[str, ...]:
    from .errors import ExportError

    kinds = tuple(dict.fromkeys(k.strip() for k in (given or "").split(",") if k.strip()))
    if unknown := [k for k in kinds if k not in ("srt", "vtt")]:
        raise ExportError(f"--captions {given}: unknown format(s) {', '.join(unknown)}; choose srt, vtt or srt,vtt")
    return kinds


def _consumer_flags(p: argparse.ArgumentParser, whose: str) -> None:
    """--target, --gltf-compression and --textures: what the file's consumer opens (line.targets)."""
    from .line.options import GLTF_COMPRESSIONS, TEXTURES
    from .line.targets import TARGETS

    p.add_argument("--target", choices=tuple(TARGETS), help=f"{whose}consumer preset: formats, interpolation, fps, compression and textures "
                   "for it (explicit flags win)")
    p.add_argument("--gltf-compression", choices=GLTF_COMPRESSIONS, help=f"{whose}avatar's meshopt + quantized data: keep (default) "
                   "or none (decoded into float buffers)")
    p.add_argument("--textures", choices=TEXTURES, help=f"{whose}avatar's WebP textures: keep (default) or png")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number of 1 or more")
    return value


class Terminated(KeyboardInterrupt):
    """SIGTERM (a job cancelled, `timeout`, a container stopped), met as Ctrl-C is: what finished is kept."""


def _stop_on_sigterm() -> None:
    import signal

    def stop(signum, frame):
        raise Terminated

    signal.signal(signal.SIGTERM, stop)


def cmd_bake(args: argparse.Namespace) -> int:
    from .workers import first_bake, warm_workers

    _stop_on_sigterm()
    if first_bake(args.jobs, args.force, args.scheduler, args.out):
        warm_workers()  # before the pipeline's imports here: the workers' parent imports it meanwhile
    from .batch import BakeOptions, bake
    from .errors import SchemaError
    from .progress import for_terminal

    formats = tuple(f.strip() for f in args.formats.split(",")) if args.formats else None
    try:
        manifest = bake(args.script, args.out, BakeOptions(jobs=args.jobs, force=args.force, formats=formats,
                                                           allow_outside=args.allow_outside, scheduler=args.scheduler,
                                                           lods=_lod_ratios(args.lods) or None, solver=args.solver,
                                                           flat_timeline=args.flat_timeline, mesh=args.mesh,
                                                           heads=_pairs(args.head, "--head", "NAME=PATH"),
                                                           columns=_pairs(args.column, "--column", "FIELD=HEADER"),
                                                           captions=_captions(args.captions), target=args.target,
                                                           gltf_compression=args.gltf_compression, textures=args.textures,
                                                           standalone=args.standalone, clips_per_file=args.clips_per_file),
                        for_terminal(args.quiet or args.json))
    except SchemaError as error:
        print(f"assetgen: error: {error}", file=sys.stderr)
        return 2
    summary = {**manifest["run"], "duration": manifest["summary"]["duration"]}
    if args.quiet or args.json:  # a failed line's reason always reaches the user
        for entry in manifest["lines"]:
            if entry["status"] == "failed":
                print(f"assetgen: failed {entry['id']}: {entry['error']}", file=sys.stderr)
    from .review.marks import MARKS_FILE, summary_json, summary_lines

    if args.json:
        _print_json({**summary, **({"review": summary_json(args.out, manifest)} if (args.out / MARKS_FILE).exists() else {})})
    elif not args.quiet:
        print(f"{summary['baked']} baked, {summary['skipped']} unchanged, {summary['failed']} failed of {summary['total']} "
              f"lines ({summary['duration']:.1f} s of dialogue); manifest: {Path(args.out) / 'manifest.json'}")
        for entry in manifest["lines"]:
            if entry["status"] == "failed":
                print(f"  failed {entry['id']}: {entry['error']}")
        for line in summary_lines(args.out, manifest):  # a reviewer's marks (assetgen review), stale where re-baked since
            print(line)
    return 3 if summary["failed"] else 0


def cmd_audit(args: argparse.Namespace) -> int:
    from .batch.audit import audit

    checks, orphans = audit(args.table, args.audio_dir, dict(_pairs(args.column, "--column", "FIELD=HEADER")), args.lang)
    problems = [c for c in checks if c.status != "ok"]
    if args.json:
        _print_json({"lines": [c.as_dict() for c in checks], "orphans": orphans,
                     "summary": {"rows": len(checks), "ok": len(checks) - len(problems), "problems": len(problems),
                                 "orphans": len(orphans)}})
    else:
        for c in problems:
            seconds = f" ({c.seconds:.1f} s of speech, the text reads in {c.expected:.1f} s)" if c.seconds and c.expected else ""
            print(f"  {c.status:<10} row {c.row} {c.id}: {c.take or ''}{seconds} {c.note}".rstrip())
        for name in orphans:
            print(f"  {'orphan':<10} {name}: no row names this take")
        print(f"{len(checks) - len(problems)} of {len(checks)} takes ok, {len(problems)} to check, {len(orphans)} orphan takes "
              f"in {args.audio_dir}")
    return 3 if problems or orphans else 0


def cmd_preview(args: argparse.Namespace) -> int:
    from .preview import PreviewOptions, Setting, preview

    options = PreviewOptions(fps=args.fps, size=args.size, cell=args.cell, head=args.head, baked=args.baked, palette=args.palette,
                             settings=tuple(Setting.parse(s) for s in args.settings.split(",") if s.strip()),
                             outputs=tuple(o.strip() for o in args.only.split(",") if o.strip()))
    for result in preview(args.source, args.out, options):
        for warning in result.warnings:
            print(f"assetgen: warning: {warning}", file=sys.stderr)
        for path in result.paths:
            print(f"wrote {path}")
    return 0


def cmd_review(args: argparse.Namespace) -> int:
    from .review import ServeOptions, serve_review, write_review

    page = write_review(args.bake)
    for note in page.notes:
        print(f"assetgen: warning: {note}", file=sys.stderr)
    print(f"wrote {page.path}: {page.lines} lines, worst first")
    if not args.serve:
        print(f"open it in a browser for the list and the marks; the 3D player needs: assetgen review {args.bake} --serve")
        return 0
    server = serve_review(args.bake, ServeOptions(port=args.port))
    print(f"serving {args.bake} at {server.url} (127.0.0.1 only; Ctrl-C stops)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        print("stopped")
    finally:
        server.server_close()
    return 0


def cmd_edits(args: argparse.Namespace) -> int:
    from .line.edits import CaptureOptions, capture_edits

    edits = capture_edits(args.baseline, args.edited, CaptureOptions(mode=args.mode), report=args.report)
    edits.write(args.out)
    for note in edits.notes:
        print(f"assetgen: warning: {note}", file=sys.stderr)
    spans, shapes = len(edits.spans), len({s.shape for s in edits.spans})
    print(f"wrote {args.out}: {spans} {args.mode} span{'s' * (spans != 1)} on {shapes} shape{'s' * (shapes != 1)}")
    for span in edits.spans:
        phones = " ".join(p.ipa or "|" for p in edits.phones[span.start.phone:span.end.phone + 1])
        print(f"  {span.shape:<24} {span.start.time:.3f}-{span.end.time:.3f} s  phones {span.start.phone}-{span.end.phone} "
              f"({phones})  largest change {span.change:.3f}")
    return 0


def _head_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("head", type=Path, help=f"head file: {supported()}")
    parser.add_argument("--mesh", help="mesh name (or USD prim path) when the file holds several")
    parser.add_argument("--binding", type=Path, help="viseme binding JSON (default: auto-detect from templates/visemes/)")
    parser.add_argument("--json", action="store_true", help="print JSON")


SOLVER_CHOICES = ["auto", "banded", "clarabel", "daqp", "sqp"]  # trajectory.solve.SOLVERS (not imported: the CLI starts fast)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="assetgen", description="Dialogue to talking-head animation assets.")
    parser.add_argument("--version", action="version", version=f"assetgen {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("inspect", help="summarise a head: mesh, shapes, units, viseme binding")
    _head_arguments(p)
    p.set_defaults(run=cmd_inspect)
    p = sub.add_parser("basis", help="PCA of the head's 15 viseme shapes")
    _head_arguments(p)
    p.add_argument("--components", type=int, default=BasisOptions.components, help="principal components to keep (default 8)")
    p.add_argument("--out", type=Path, help="save the basis as .npz for later bakes")
    p.set_defaults(run=cmd_basis)
    p = sub.add_parser("solve", help="solve trajectory problems from a JSON file (schemas/problem.schema.json)")
    p.add_argument("problems", type=Path, help="problems JSON")
    p.add_argument("--solver", choices=SOLVER_CHOICES, default="auto", help="QP solver (default auto: banded interior point, fallbacks Clarabel, DAQP)")
    p.add_argument("--json", action="store_true", help="print JSON with the curves (knots, coefficients)")
    p.set_defaults(run=cmd_solve)
    p = sub.add_parser("bake", help="bake every line of a dialogue script (re-bakes only what changed)")
    p.add_argument("script", type=Path, help="dialogue script .yaml/.json (schemas/dialogue.schema.json) or a loc table .csv/.tsv")
    p.add_argument("--head", action="append", metavar="NAME=PATH", help="a head for a loc table's speakers (repeatable); overrides a script's head of that name")
    p.add_argument("--column", action="append", metavar="FIELD=HEADER", help="a loc table's column for a field when its header is another (repeatable), e.g. --column id=LineID")
    p.add_argument("--out", type=Path, default=Path("out"), help="output folder (default: out)")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: the cores)")
    p.add_argument("--lods", metavar="R,R,...", help="levels of detail for every line, e.g. 1.0,0.5,0.25")
    p.add_argument("--scheduler", metavar="ADDRESS", help="bake on a Dask cluster, e.g. tcp://host:8786 (pip install 'assetgen[dask]')")
    p.add_argument("--formats", help="override every line's formats, e.g. glb,usdc")
    p.add_argument("--force", action="store_true", help="re-bake unchanged lines too")
    p.add_argument("--mesh", help="every head's face mesh (name or USD prim path; per head: heads: {NAME: {path: ..., mesh: ...}})")
    p.add_argument("--solver", choices=SOLVER_CHOICES, help="override every line's trajectory solver (default auto)")
    p.add_argument("--allow-outside", action="store_true", help="allow heads, audio and timing outside the script's folder")
    p.add_argument("--captions", metavar="srt,vtt", help="also write every line's captions and dialogue.srt / dialogue.vtt on the scene's timeline")
    _consumer_flags(p, "every line's ")
    p.add_argument("--flat-timeline", action="store_true",
                   help="also write dialogue.flat.usdc: the timeline with its value clips baked, for viewers without clips (Blender)")
    p.add_argument("--standalone", action="store_true",
                   help="line and clip glTF files that carry the whole head and their keys (default: lines share heads/NAME.bin, clip files the lines' keys too)")
    p.add_argument("--clips-per-file", type=_positive_int, default=500, metavar="N",
                   help="at most N lines a clip file (heads/NAME.glb, NAME.2.glb, ...; default 500)")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(run=cmd_bake)
    p = sub.add_parser("audit", help="check a delivered VO folder against a loc table: missing, orphan, silent, too long or short takes")
    p.add_argument("table", type=Path, help="the loc table .csv/.tsv")
    p.add_argument("--audio-dir", type=Path, required=True, help="the folder the takes were delivered in")
    p.add_argument("--column", action="append", metavar="FIELD=HEADER", help="a column for a field when its header is another (repeatable)")
    p.add_argument("--lang", default=LINE.language, help="the lines' language when the table has no language column")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=cmd_audit)
    p = sub.add_parser("export", help="bake one line of dialogue to glTF/GLB and USD with audio and a report")
    p.add_argument("text", help="the line of dialogue")
    p.add_argument("--head", type=Path, required=True, help="head file (see inspect)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--id", default="line", help="file stem (default: line)")
    p.add_argument("--formats", help=f"comma list of {', '.join(FORMATS)} (default {','.join(LINE.formats)}, or the --target's)")
    p.add_argument("--basis", choices=BASES, default=LINE.basis)
    p.add_argument("--interpolation", choices=INTERPOLATIONS, help=f"glTF weight keys (default {LINE.interpolation}, or the --target's)")
    p.add_argument("--fps", type=float, help=f"frames a second (default {LINE.fps:g}, or the --target's)")
    _consumer_flags(p, "the ")
    p.add_argument("--backend", choices=BACKENDS, default=LINE.backend)
    p.add_argument("--lang", default=LINE.language)
    p.add_argument("--style", default=LINE.style, help="constraint style: normal, emphasis, mumble or a preset file")
    p.add_argument("--rate", type=float, default=LINE.rate)
    p.add_argument("--binding", type=Path, help="viseme binding JSON (default: auto-detect)")
    p.add_argument("--mesh", help="the head's mesh when its file holds several (default: the largest that binds the visemes)")
    p.add_argument("--mp3", action="store_true", help="also write ID.mp3 for glTF's KHR_audio_emitter (when there is audio)")
    p.add_argument("--captions", metavar="srt,vtt", help="also write ID.srt and/or ID.vtt, timed from the phones")
    p.add_argument("--audio", type=Path, metavar="REC", help="the line's recording (WAV/FLAC/OGG/MP3): aligned to TEXT unless --timing")
    p.add_argument("--timing", type=Path, help="the recording's timing file (TextGrid, labels, Rhubarb, ...)")
    p.add_argument("--lods", metavar="R,R,...", help="levels of detail as vertex fractions, e.g. 1.0,0.5,0.25")
    p.add_argument("--solver", choices=SOLVER_CHOICES, default=LINE.solver, help="trajectory QP solver (default auto)")
    p.add_argument("--pins", type=Path, metavar="PINS.json", help="pins: at a moment of the line a viseme has a weight")
    p.add_argument("--edits", type=Path, metavar="LINE.edits.json", help="an animator's edits (assetgen edits), kept as constraints")
    p.add_argument("--intensity", type=float, default=LINE.intensity, help="each target's distance from rest × this, 0–2 (default 1)")
    p.add_argument("--lag-ms", type=float, default=LINE.lag_ms, help="the animation leads the audio by this many ms (default 0)")
    p.add_argument("--no-seal", action="store_true", help="do not hold every /p b m/ closed (the style's seal_gap_mm)")
    p.add_argument("--gestures", nargs="?", const="", metavar="JSON",
                   help="blinks, brows, head nods and sway under the speech; optionally {blink_rate, brows, head, gaze, seed} as JSON")
    p.add_argument("--emotion", metavar="NAME[:AMOUNT]",
                   help="an emotion over the line (happy, sad, angry, surprised or a shape of the head; amount 0–1, default 1), "
                        "or JSON: {name, amount, from, to, attack, release} or a list of them")
    p.set_defaults(run=cmd_export)
    p = sub.add_parser("validate", help="check USD and glTF files with the real validators and our own checks")
    p.add_argument("files", type=Path, nargs="+")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=cmd_validate)
    p = sub.add_parser("phonemes", help="text or a timing file → timed phones and visemes")
    p.add_argument("text", nargs="?", help="a line of dialogue")
    p.add_argument("--lang", default=LINE.language, help="language / phoneme map (es-MX, en-US)")
    p.add_argument("--backend", choices=BACKENDS, default=LINE.backend)
    p.add_argument("--rate", type=float, default=LINE.rate, help="speaking-rate factor (0.5 = half speed)")
    p.add_argument("--lines", type=Path, help="a text file, one line of dialogue per line (JSON list out)")
    p.add_argument("--timing", type=Path, help="a timing file of recorded dialogue")
    p.add_argument("--format", default="auto", help="timing file format (auto, textgrid, audacity, htk, esps, rhubarb, papagayo, moho)")
    p.add_argument("--align", type=Path, metavar="REC", help="a recording of TEXT: time the text's phones on it (WAV/FLAC/OGG/MP3)")
    p.add_argument("--wav", type=Path, help="write the audio here (synthesized, or the recording as 16-bit PCM)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=cmd_phonemes)
    p = sub.add_parser("paper-figures", help="the paper's 'hola, cómo estás?' experiment: Figs. 7-10 analogues + summary.json")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.set_defaults(run=cmd_paper_figures)
    p = sub.add_parser("preview", help="curves plot, contact sheet and MP4 (with audio) of baked lines")
    p.add_argument("source", type=Path, help="an ID.report.json, a line folder holding one, or a baked dialogue script")
    p.add_argument("--out", type=Path, required=True, help="output folder (ID.curves.png, ID.sheet.png, ID.mp4 per line)")
    p.add_argument("--fps", type=float, default=30.0, help="MP4 frame rate (default 30)")
    p.add_argument("--size", type=int, default=512, help="MP4 width and height in pixels, even (default 512)")
    p.add_argument("--cell", type=int, default=160, help="contact-sheet picture size in pixels (default 160)")
    p.add_argument("--head", type=Path, help="the head to pose (default: the line's own .glb/.gltf/USD head, or the script's)")
    p.add_argument("--settings", default="own,@2,mumble,@0.5",
                   help="contact-sheet rows: own (as exported), STYLE, STYLE@RATE or @RATE (default own,@2,mumble,@0.5)")
    p.add_argument("--baked", type=Path, help="for a dialogue script: its bake folder (default out)")
    p.add_argument("--only", default="curves,sheet,mp4", help="which outputs: curves, sheet, mp4 (default all)")
    p.add_argument("--palette", action="store_true", help="PNGs with a 256-colour palette (smaller, e.g. for docs)")
    p.set_defaults(run=cmd_preview)
    p = sub.add_parser("edits", help="record an animator's changes to a baked line's weights, anchored to its phones")
    p.add_argument("baseline", type=Path, help="the baked line (.glb/.gltf/.usd*, its ID.report.json beside it)")
    p.add_argument("edited", type=Path, help="the same line re-exported from a DCC after editing (glTF or USD)")
    p.add_argument("--out", type=Path, required=True, help="the edits file to write, e.g. LINE.edits.json")
    p.add_argument("--mode", choices=["owned", "offset"], default="owned",
                   help="owned: the edited values replace the solve there (default); offset: the change is added to the next solve")
    p.add_argument("--report", type=Path, help="the baseline's report (default: ID.report.json beside it)")
    p.set_defaults(run=cmd_edits)
    p = sub.add_parser("review", help="a review page for a bake: every line worst first, a 3D player with audio, marks")
    p.add_argument("bake", type=Path, help="a bake folder (assetgen bake SCRIPT --out DIR)")
    p.add_argument("--serve", action="store_true", help="serve the bake folder on 127.0.0.1 and print the page's address")
    p.add_argument("--port", type=int, help="the server's port (default 8765, or a free one when it is taken; 0: any free port)")
    p.set_defaults(run=cmd_review)
    p = sub.add_parser("sample-head", help="build the procedural sample head with its 15 visemes and 13 expression shapes")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--name", default="mara", help="file stem (default mara)")
    p.add_argument("--no-sheet", action="store_true", help="skip rendering the viseme contact sheet")
    p.set_defaults(run=cmd_sample_head)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        with one_blas_thread():  # the same bytes whatever the machine's thread count
            return args.run(args)
    except AssetgenError as error:
        print(f"assetgen: error: {error}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # output piped into head & co.
        sys.stderr.close()
        return 0
    except KeyboardInterrupt as stop:  # Ctrl-C or SIGTERM: every file is whole (written aside, then renamed)
        print(f"\nassetgen: {'terminated' if isinstance(stop, Terminated) else 'interrupted'}; nothing was left "
              "half-written (a bake kept the lines it finished: run it again to bake the rest)", file=sys.stderr)
        return 143 if isinstance(stop, Terminated) else 130


if __name__ == "__main__":
    sys.exit(main())
