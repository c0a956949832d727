"""One line of dialogue → animation assets: head → basis → phones → targets → solve → curves → files.

Writes ``OUT/ID.glb`` / ``.gltf`` / ``.usda`` / ``.usdc`` / ``.usdz`` as asked, ``OUT/ID.wav`` when the
speech backend made audio, ``OUT/ID.head.usdc`` (the head layer the USD line layers reference) and
``OUT/ID.report.json`` — enough to re-evaluate every curve with scipy. Every file is written atomically
and the same inputs give byte-identical files (the report holds no timings).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..atomic import write_bytes
from ..blas import single_threaded
from ..errors import BindingError, ExportError
from ..formats import GLTF_LINE_FORMATS, USD_LINE_FORMATS
from ..formats.audio import encode_mp3, padded
from ..formats.gltf import avatar as gltf_avatar
from ..formats.gltf import line as gltf_line
from ..formats.usd import head as usd_head
from ..formats.usd import line as usd_line
from ..head.context import HeadContext, prepare_head
from ..speech import Utterance, synthesize
from ..targets.build import build_targets, channel_targets
from ..targets.keys import PhonemeMap, animation_time, utterance_json, viseme_keys
from ..targets.presets import ConstraintPreset
from ..trajectory.joint import solve_channels
from ..trajectory.solve import SolveOptions, solve_line
from .arrays import SUFFIX as CURVES_SUFFIX
from .arrays import arrays_of, write_arrays
from .curves import CurveOptions, line_curves, resampled
from .directions import LineDirections, direction_report
from .options import ExportOptions, check_options
from .report import (
    LineReport,
    Normalisation,
    ReportAvatar,
    ReportComponent,
    ReportOutput,
    ReportPhone,
    VisemeChannels,
    stored_solve,
)


def _solve_setup(utterance: Utterance, phoneme_map: PhonemeMap, basis, preset: ConstraintPreset, rate: float,
                 on_infeasible: str | None, gamma: float | None, solver: str):
    keys, duration = viseme_keys(utterance, phoneme_map, preset.weights)
    policy = on_infeasible or preset.on_infeasible
    options = SolveOptions(solver=solver, on_infeasible=policy, knots_per_gap=preset.knots_per_gap)
    if not any(p.emphasis for p in utterance.phones):
        return build_targets(keys, duration, basis, preset, rate=rate, gamma=gamma), options
    from ..errors import InfeasibleTrajectoryError
    from ..targets.keys import key_emphasis

    emphasis = key_emphasis(utterance, phoneme_map, preset.weights)
    if policy not in ("relax-acceleration", "relax-ranges"):  # soft, error: the line's policy meets the emphasis as asked
        return build_targets(keys, duration, basis, preset, rate=rate, gamma=gamma, emphasis=emphasis), options
    # A word's emphasis is local: it must not change the rest of the line through the line's γ or its ranges. The line
    # keeps the γ its plain reading is solved at, and an emphasized key's range narrows as far as that γ allows.
    plain = build_targets(keys, duration, basis, preset, rate=rate, gamma=gamma)
    probe = solve_channels("plain reading", channel_targets(plain, basis), options)
    gamma = (preset.gamma if gamma is None else gamma) * probe.gamma_scale
    strict = dataclasses.replace(options, on_infeasible="error")

    def emphasized(reach: float):
        return build_targets(keys, duration, basis, preset, rate=rate, gamma=gamma, emphasis=emphasis, emphasis_reach=reach)

    def holds(reach: float) -> bool:
        try:
            solve_channels("emphasis", channel_targets(emphasized(reach), basis), strict)
        except InfeasibleTrajectoryError:
            return False
        return True

    reach = 0.0 if probe.policy == "relax-ranges" else 1.0  # ranges that already give way without emphasis do not narrow
    if reach and not holds(1.0):
        low, high = 0.0, 1.0  # a reach that holds (0: the plain reading does, at this γ), one that does not
        for _ in range(6):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if holds(middle) else (low, middle)
        reach = low
    return emphasized(reach), options


def solve_utterance(utterance: Utterance, phoneme_map: PhonemeMap, basis, preset: ConstraintPreset, line_id: str,
                    rate: float = 1.0, on_infeasible: str | None = None, gamma: float | None = None, solver: str = "auto",
                    directions: LineDirections | None = None) -> tuple:
    """Timed phones → viseme targets → one solved trajectory per PC (the paper's method, the ``pcs`` basis):
    ``(LineTargets, [Trajectory])``.

    ``rate`` scales the phones' times (0.5 = half speed); ``on_infeasible`` and ``gamma`` override the
    style's policy and acceleration bound.
    """
    targets, options = _solve_setup(utterance, phoneme_map, basis, preset, rate, on_infeasible, gamma, solver)
    if directions is not None:  # the per-PC solve has no channels to pin or seal: only the intensity applies
        targets = directions.scaled(targets)
    return targets, solve_line(line_id, targets.start, targets.end, list(targets.components), options)


def solve_utterance_channels(utterance: Utterance, phoneme_map: PhonemeMap, basis, preset: ConstraintPreset, line_id: str,
                             rate: float = 1.0, on_infeasible: str | None = None, gamma: float | None = None,
                             solver: str = "auto", directions: LineDirections | None = None) -> tuple:
    """The same targets solved jointly over the viseme channels (the ``visemes`` basis):
    ``(LineTargets, ChannelSolution)``; the solution's ``trajectories`` are its PC curves. ``directions``: pins,
    edits, the seal rule and the intensity, as constraints of the same QP."""
    targets, options = _solve_setup(utterance, phoneme_map, basis, preset, rate, on_infeasible, gamma, solver)
    rows = None
    if directions is not None:
        targets = directions.scaled(targets)
        rows = directions.rows(utterance, targets, rate, f"line '{line_id}'")
    return targets, solve_channels(line_id, dataclasses.replace(channel_targets(targets, basis), rows=rows), options)


def solve_for_basis(basis_kind: str, *args, **kwargs) -> tuple:
    """``(LineTargets, [Trajectory], ChannelSolution or None)`` for the ``visemes`` or ``pcs`` basis."""
    if basis_kind == "visemes":
        targets, channels = solve_utterance_channels(*args, **kwargs)
        return targets, channels.trajectories, channels
    targets, trajectories = solve_utterance(*args, **kwargs)
    return targets, trajectories, None


@single_threaded
def export_line(text: str, head: HeadContext | Path | str, out_dir: Path | str, line_id: str,
                options: ExportOptions = ExportOptions(), head_layer: Path | None = None,
                utterance: Utterance | None = None, gamma: float | None = None, head_buffer: Path | None = None) -> dict:
    """Bake one line; returns the report written to ``OUT/ID.report.json`` (``report.LineReport.to_dict``).

    ``head_layer``: an existing USD head layer to reference (a batch writes one per head); else the line
    writes ``OUT/ID.head.usdc``. ``utterance``: phones (and audio) from elsewhere, e.g. a recording's
    timing file; else the text is synthesized. ``gamma`` overrides the style's acceleration bound.
    ``head_buffer``: the glTF lines keep the head's binary part in that shared file (a batch: one per head).
    """
    check_options(options)
    out_dir = Path(out_dir)
    context = head if isinstance(head, HeadContext) else prepare_head(head, options.binding, options.mesh)
    head, basis = context.head, context.basis
    preset = ConstraintPreset.load(options.style)
    if utterance is None:
        utterance = synthesize(text, options.backend, options.language, options.rate if options.backend != "rules" else 1.0)
    phoneme_map = PhonemeMap.load(options.language)
    rate = options.rate if utterance.backend == "rules" else 1.0  # engines already spoke at the rate; recordings are as recorded
    emotion = None
    if options.emotion and options.basis == "visemes":  # before the solve: the seal rule takes it as an offset
        from ..gestures.bake import line_emotion
        from ..targets.keys import KeyOptions

        end = animation_time(utterance.duration, rate) + KeyOptions().lead_s / rate
        emotion = line_emotion(options.emotion, context, utterance, rate, end, line_id)
    directions, warnings = line_directions(options, preset, context, emotion)
    warnings = list(utterance.warnings) + warnings + (emotion.notes() if emotion is not None else [])
    if options.basis == "pcs" and (options.pins or options.edits):
        warnings.append("pins and edits steer the viseme channels: the pcs basis solves without them (use --basis visemes)")
    solve = (options.basis, utterance, phoneme_map, basis, preset, line_id, rate, options.on_infeasible, gamma, options.solver)
    edits_entries = []
    if options.edits and options.basis == "visemes":
        directions, edits_entries, notes = _with_edits(options, directions, context, utterance, rate, line_id, solve)
        warnings += notes
    targets, trajectories, channels = solve_for_basis(*solve, directions=directions)
    curves = line_curves(trajectories, context, targets, CurveOptions(basis=options.basis, fps=options.fps), channels)
    if emotion is not None and directions.seal_limit_m is not None:  # the seal wins where the visemes cannot close under it
        emotion = _sealed(emotion, context, directions, targets, curves)
        if emotion.notches:  # solve again with the layer as it gives way there, so the visemes need not give way for it
            directions = dataclasses.replace(directions, seal_offset=emotion.seal_offset(context.lips))
            targets, trajectories, channels = solve_for_basis(*solve, directions=directions)
            curves = line_curves(trajectories, context, targets, CurveOptions(basis=options.basis, fps=options.fps), channels)
            emotion = _sealed(emotion, context, directions, targets, curves)
    if options.interpolation == "linear":
        curves = resampled(curves, options.fps)
    written, gestures = curves, None
    if options.emotion and options.basis == "pcs":
        warnings.append("emotion: the pcs basis drives PC shapes, not the head's own: the emotion is left out (use --basis visemes)")
    if options.gestures is not None or emotion is not None:  # a layer after the solve: the lip channels' columns stay
        from ..gestures.bake import line_gestures
        from ..gestures.layer import with_gestures

        usd_avatar = bool(set(USD_LINE_FORMATS) & set(options.formats)) and context.usd_avatar(options.basis, options.lods)[0] is not None
        own = bool(options.lods) or options.basis == "pcs" or not gltf_avatar.is_avatar(head.source)
        gestures = line_gestures(options.gestures, context, utterance, rate, curves, line_id, options.basis, usd_avatar, emotion, own)
        written = with_gestures(curves, gestures.layer)
        warnings += gestures.warnings
    turn = gestures.turn if gestures else None

    outputs: dict[str, Path] = {}
    audio = wav = None
    if utterance.audio is not None:  # silence for the rests, so sound and curves both start at time 0
        lead = animation_time(0.0, rate) + options.lag_ms / 1000  # a positive lag: the mouth leads the sound
        if lead < 0:
            raise ExportError(f"line '{line_id}': lag_ms {options.lag_ms:g} leads the audio by more than the line's rest "
                              f"({animation_time(0.0, rate) * 1000:.0f} ms); use at least {-animation_time(0.0, rate) * 1000:.0f}")
        wav = padded(utterance.audio, lead, targets.end - targets.start, f"{line_id} audio")
        audio = write_bytes(out_dir / f"{line_id}.wav", wav)
    audio_ref = {"uri": audio.name, "mimeType": "audio/wav"} if audio else None
    mp3 = None
    if audio and options.mp3 and set(GLTF_LINE_FORMATS) & set(options.formats):
        mp3 = write_bytes(out_dir / f"{line_id}.mp3", encode_mp3(wav, f"{line_id} audio"))
        audio_ref["mp3"] = mp3.name
    lods = context.lods(options.basis, options.lods)
    levels = tuple(level.head for level in lods) or (curves.rig,)  # level 0 first: the full rig unless the ratios skip it
    for fmt in GLTF_LINE_FORMATS:
        if fmt in options.formats:
            outputs[fmt] = gltf_line.write_line(levels[0], written, line_id, out_dir / f"{line_id}.{fmt}", options.interpolation,
                                                  audio_ref, lods=levels[1:], head_buffer=head_buffer,
                                                  head_turn=turn, compression=options.gltf_compression, textures=options.textures)
    usd_formats = [f for f in USD_LINE_FORMATS if f in options.formats]
    avatar = None
    if usd_formats:
        avatar, why = context.usd_avatar(options.basis, options.lods)
        if avatar:
            head_layer = avatar.asset
            warnings += [f"skeleton {s} of {avatar.asset.name} had its own animation, unlike the others; the line's replaces it"
                         for s in avatar.replaced]
        elif why:
            warnings.append(f"{head.label}: the USD lines play on a copy of the face mesh, not the asset itself: {why}")
        if head_layer is None:
            head_layer = usd_head.write(levels[0], out_dir / f"{line_id}.head.usdc", lods=levels[1:])
            outputs["head"] = head_layer
        every = options.basis == "visemes" and (options.usd_all_shapes or gestures is not None)
        usd_turn = turn
        if avatar and turn is not None and usd_line.head_joint(avatar, turn) is None:
            warnings.append(f"gestures: {avatar.asset.name}'s skeletons have no head or neck joint the expression bindings "
                            "name; its USD lines keep the head still (the glTF's turns)")
        if every and turn is None:  # the head's joint keyed still: a timeline's lines all key it
            from ..gestures.layer import HeadTurn

            usd_turn = HeadTurn.build((), float(curves.times[-1]), head.up_axis, context.pivot.point, context.expressions.joint)
        for fmt in usd_formats:
            outputs[fmt] = usd_line.write_line(head_layer, curves.rig, _every_shape(written, curves.channels) if every else written,
                                                 out_dir / f"{line_id}.{fmt}", options.fps, audio, avatar, head_turn=usd_turn)
    if audio:
        outputs["wav"] = audio
    if mp3:
        outputs["mp3"] = mp3

    phones = tuple(ReportPhone.of(p, rate, spoken) for p, spoken in zip(utterance_json(utterance, phoneme_map)["phones"], utterance.phones))
    if options.captions:  # timed from the phones the mouth plays, on the animation's clock
        from .captions import cues, timed_words, write_captions

        outputs.update(write_captions(cues(timed_words(text, phones)), out_dir, line_id, options.captions))
    # the report describes the curves file: its values at the file's precision
    components = tuple(ReportComponent.of(t, c) for t, c in zip(trajectories, targets.components))
    joint, solve = VisemeChannels.of(channels), tuple(stored_solve(t.report) for t in trajectories)
    outputs["curves"] = write_arrays(out_dir / f"{line_id}{CURVES_SUFFIX}", arrays_of(components, joint, solve))  # the bulk, not the JSON
    report = LineReport(
        id=line_id, text=text, duration=targets.end - targets.start,
        phones=phones,
        solve=solve,
        components=components, viseme_channels=joint, normalisation=Normalisation(targets.rest, targets.scale),
        audio_source=utterance.audio_source, alignment=utterance.alignment, warnings=tuple(warnings),
        usd_avatar=ReportAvatar.of(avatar), mesh=head.mesh_name, basis=options.basis, style=options.style, rate=rate,
        fps=options.fps, channels=tuple(curves.channels), lods=tuple(level.report.to_dict() for level in lods),
        max_deviation_m=curves.max_deviation_m, fit_deviation_m=curves.fit_deviation_m, weights_clipped=curves.clipped,
        outputs={fmt: ReportOutput.of(path) for fmt, path in outputs.items()},
        directions=tuple(direction_report(directions, channels.directions if channels else (), utterance, options.lag_ms,
                                          channels.relaxed_spans if channels else ()) + edits_entries),
        intensity=options.intensity, lag_ms=options.lag_ms, gestures=gestures.report if gestures else None,
        emotion=emotion.report() if emotion is not None else None)
    return report.written(out_dir / f"{line_id}.report.json")


def _every_shape(written, lips: tuple[str, ...]):
    """``written`` (the line's curves, with its gestures' shapes after ``lips``, its channels) with every shape of the
    rig as a channel: the channels first, then all the others in the rig's order, 0 where nothing drives them. One
    blendShapes list for every line of a head, with gestures or an emotion or neither (a dialogue's timeline clips
    them all)."""
    names = tuple(lips) + tuple(n for n in written.rig.shape_names if n not in lips)
    if names == tuple(written.channels):
        return written
    column = {name: k for k, name in enumerate(written.channels)}

    def spread(a):
        if a is None:
            return None
        out = np.zeros((len(written.times), len(names)))
        for k, name in enumerate(names):
            if name in column:
                out[:, k] = a[:, column[name]]
        return out

    return dataclasses.replace(written, channels=names, weights=spread(written.weights), in_tangents=spread(written.in_tangents),
                               out_tangents=spread(written.out_tangents))


def _sealed(emotion, context: HeadContext, directions: LineDirections, targets, curves):
    """The emotion layer giving way at the closures the solved visemes do not seal under it (``LineEmotion.sealed``)."""
    from ..targets.seals import bilabial_times

    seals = bilabial_times(targets)
    lips = context.lips
    gaps = lips.gaps(curves.sample(seals), curves.channels) if len(seals) else np.zeros((0, len(lips)))
    return emotion.sealed(lips, directions.seal_limit_m, seals, gaps)


def line_directions(options: ExportOptions, preset: ConstraintPreset, context: HeadContext,
                    emotion=None) -> tuple[LineDirections, list[str]]:
    """The line's pins, intensity and seal rule (the style's ``seal_gap_mm`` on the visemes basis), and why the
    seal rule is off when the head's B.M.P closes no lips to hold. ``emotion`` (``gestures.bake.LineEmotion``): its
    shapes' share of the lips' gaps is a fixed offset of the seal rows."""
    seal_mm = preset.seal_gap_mm if options.seal and options.basis == "visemes" else None
    lips, warnings = None, []
    if seal_mm is not None:
        try:
            lips = context.lips
        except BindingError as error:  # a head without lips to close (a test mesh, a mask): the line still bakes
            seal_mm, warnings = None, [f"no seal rule for /p b m/: {error}"]
    directions = LineDirections(pins=options.pins, intensity=options.intensity,
                                seal_limit_m=None if seal_mm is None else seal_mm / 1000, lips=lips,
                                fit=context.viseme_fit if lips is not None else None,
                                seal_offset=emotion.seal_offset(lips) if emotion is not None and lips is not None else None)
    return directions, warnings


def _with_edits(options: ExportOptions, directions: LineDirections, context: HeadContext, utterance: Utterance, rate: float,
                line_id: str, solve: tuple) -> tuple[LineDirections, list[dict], list[str]]:
    """The line's directions with an animator's edits (``line.edits``) as rows, put on the line's phones as timed
    now; the spans that cannot be placed are reported, never dropped from the file. An offset span rides on the
    solve without the edits, so that solve comes first."""
    from ..targets.edits import edit_rows
    from ..targets.keys import KeyOptions
    from .edits import LineEdits, line_phones, resolve

    edits = LineEdits.read(options.edits)
    fit = context.viseme_fit
    resolution = resolve(edits, line_phones(utterance, rate), shapes=fit.names)
    solved = None
    if any(span.kind == "offset" for span in resolution.spans):
        targets, trajectories, channels = solve_for_basis(*solve, directions=directions)
        solved = line_curves(trajectories, context, targets, CurveOptions(basis="visemes", fps=options.fps), channels).sample
    end = animation_time(utterance.duration, rate) + KeyOptions().lead_s / rate
    rows = edit_rows(resolution.spans, fit, fit.names, solved_weights=solved, window=(0.0, end))
    entries = [{"kind": "edit", "label": f"edit {u.span}", "shape": u.shape, "held": False, "not_applied": u.reason}
               for u in resolution.unresolved]
    return dataclasses.replace(directions, edits=rows if len(rows) else None), entries, resolution.messages(f"line '{line_id}'")
