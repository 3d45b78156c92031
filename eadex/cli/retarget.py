"""``eadex retarget`` (a human sequence -> one robot hand) and ``eadex demos`` (the built-in demos).

SEQUENCE may be a processed ARCTIC file (``sequences/*.npy``: contacts and object poses stay in
ARCTIC's own object frames, recorded as ``meta.object_frames = "arctic:<object>"``; replaying or
penetration-checking such a demo needs the ARCTIC object imported as an asset — ``eadex assets
import-object`` of its part meshes with axis 0 0 -1, origin 0 keeps ARCTIC's frames — given with
``--object-asset``; the built-in box/mixer/waffleiron have other geometry and frames) or a
raw-layout sequence (``DIR/NAME`` or ``DIR/NAME.mano.npy``, skeleton-hand parameters) on a
built-in object asset (``--object``, else its misc.json ``object``, else its ARCTIC-style name
``{object}_{action}_{nn}``: ``box_use_01`` is on ``box``; otherwise pass ``--object``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any


def hand_arg(value: str) -> str:
    """argparse type of ``--hand``: a registered hand name or a hand folder (``spec.yaml`` in it)."""
    from eadex import hands

    if value in hands.names() or hands.is_hand_dir(value):
        return value
    raise argparse.ArgumentTypeError(
        f"unknown hand {value!r}: choose from {', '.join(hands.names())}, or give a hand folder (spec.yaml)"
    )


def hand_help() -> str:
    """``--hand`` help listing the registry's hands."""
    from eadex import hands

    return f"robot hand: {{{','.join(hands.names())}}}, or a hand folder made by `eadex assets import-hand`"


def register(sub: Any) -> None:
    """Add the ``retarget`` and ``demos`` subcommands."""
    p = sub.add_parser("retarget", help="retarget a human sequence to a robot hand", description=__doc__)
    p.add_argument("sequence", help="processed ARCTIC .npy, or raw DIR/NAME[.mano.npy]")
    p.add_argument("--hand", required=True, type=hand_arg, metavar="HAND", help=hand_help())
    p.add_argument("--side", default="both", choices=("left", "right", "both"))
    p.add_argument("--object", default=None, help="built-in object asset of a raw sequence")
    p.add_argument(
        "--object-asset",
        default=None,
        metavar="DIR",
        help="asset folder of the sequence's object for the penetration check of a processed file "
        "(ARCTIC frames: `eadex assets import-object` of the ARCTIC part meshes, axis 0 0 -1)",
    )
    p.add_argument("-o", "--output", default=None, help="write the RetargetedDemo (.npz) here")
    p.add_argument("--json", action="store_true", help="print the quality report as one JSON object")
    p.add_argument("--no-penetration", action="store_true", help="skip the (geometric) penetration check")
    p.add_argument(
        "--keep-penetration",
        action="store_true",
        help="do not push the reference hands out of the object before the check",
    )
    p.set_defaults(func=_retarget)

    d = sub.add_parser("demos", help="built-in demonstrations: list, build, show")
    dsub = d.add_subparsers(dest="demos_command", metavar="ACTION")
    ls = dsub.add_parser("list", help="list built-in demos and their cache state")
    ls.set_defaults(func=_demos_list)
    b = dsub.add_parser("build", help="build (and cache) built-in demos")
    b.add_argument("--hand", default=None, type=hand_arg, metavar="HAND", help=f"{hand_help()} (default: all built-in)")
    b.add_argument("--object", default=None)
    b.add_argument("--rebuild", action="store_true", help="ignore the cache")
    b.add_argument("--regenerate-data", action="store_true", help="rewrite the packaged human sequences first")
    b.set_defaults(func=_demos_build)
    s = dsub.add_parser("show", help="quality report (and optional replay) of one built-in demo")
    s.add_argument("hand", type=hand_arg, metavar="HAND", help=hand_help())
    s.add_argument("object")
    s.add_argument("--replay", action="store_true", help="replay open-loop in MuJoCo and print the lid angle")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_demos_show)
    d.set_defaults(func=lambda a: (d.print_help(), 2)[1])


def _human(args: argparse.Namespace) -> tuple[Any, str | None]:
    """The HumanDemo of ``args.sequence`` and the built-in object it is on (None for ARCTIC objects)."""
    from eadex import objects
    from eadex.demo.arctic import object_from_name, raw_paths, read_processed, read_raw
    from eadex.demo.retarget import human_from_processed, human_from_sequence

    path = Path(args.sequence)
    if path.is_file() and not path.name.endswith(".mano.npy"):
        return human_from_processed(read_processed(path)), None
    name = path.name[: -len(".mano.npy")] if path.name.endswith(".mano.npy") else path.name
    seq = read_raw(path.parent, name)
    obj = args.object or dict(seq.meta).get("object") or object_from_name(name, objects.names())
    if not obj:
        raise ValueError(
            f"{path}: cannot infer the object of sequence {name!r} (no 'object' in its misc.json, and its name "
            f"is not {{object}}_{{action}}_{{nn}} with a known object {list(objects.names())}); pass --object"
        )
    where = f"{raw_paths(path.parent, name)['misc']} (sequence {name!r})"
    return human_from_sequence(seq, objects.get(str(obj)), where=where), str(obj)


def _retarget(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from eadex import objects
    from eadex.demo.quality import build_report, penetration, resolve_penetration
    from eadex.demo.retarget import retarget_demo
    from eadex.objects.importer import load_object

    human, obj = _human(args)
    sides = ("left", "right") if args.side == "both" else (args.side,)
    demo, results = retarget_demo(human, args.hand, sides)
    report = build_report(demo.name, args.hand, results, demo.fps)
    ocfg = load_object(args.object_asset) if args.object_asset else objects.get(obj) if obj is not None else None
    if ocfg is not None and not args.no_penetration:
        if not args.keep_penetration:
            from eadex.demo.builtin import PENETRATION_ALLOWED

            demo, _ = resolve_penetration(demo, ocfg, PENETRATION_ALLOWED)
        frames, deepest = penetration(demo, ocfg)
        report = replace(report, penetration_frames=frames, penetration_max_mm=deepest, penetration_object=ocfg.name)
    elif ocfg is None:
        report = replace(report, notes=(f"penetration not checked: contacts are in {human.object_frames} frames",))
    demo = replace(demo, meta={**demo.meta, "quality": report.to_dict()})
    if args.output:
        demo.save(args.output)
    print(report.to_json() if args.json else report.summary())
    return 0


def _demos_list(args: argparse.Namespace) -> int:
    from eadex import hands
    from eadex.demo import builtin

    for obj in builtin.OBJECTS:
        for hand in hands.names():
            p = builtin.cache_path(hand, obj)
            print(f"{hand:8s} {obj:11s} {'cached' if p.is_file() else 'not built':9s} {p}")
    return 0


def _demos_build(args: argparse.Namespace) -> int:
    from eadex import hands
    from eadex.demo import builtin

    if args.regenerate_data:
        for p in builtin.generate_data():
            print(f"wrote {p}")
    for obj in [args.object] if args.object else builtin.OBJECTS:
        for hand in [args.hand] if args.hand else hands.names():
            demo = builtin.load(hand, obj, rebuild=args.rebuild)
            q = demo.meta.get("quality", {})
            errs = {s: round(v["fingertip_error_mm_median"], 1) for s, v in q.get("sides", {}).items()}
            print(
                f"{hand:8s} {obj:11s} {demo.num_frames} frames, fingertip error median (mm) {errs}, "
                f"penetration frames {q.get('penetration_frames')}"
            )
    return 0


def _demos_show(args: argparse.Namespace) -> int:
    import math

    from eadex.demo import builtin
    from eadex.demo.quality import QualityReport

    demo = builtin.load(args.hand, args.object)
    out: dict[str, Any] = {
        "hand": args.hand,
        "object": args.object,
        "frames": demo.num_frames,
        "fps": demo.fps,
        "quality": demo.meta.get("quality"),
    }
    if args.replay:
        from eadex.rollout import replay_final_angle

        final, peak = replay_final_angle(demo, args.object)
        out["replay_final_angle_deg"], out["replay_max_angle_deg"] = math.degrees(final), math.degrees(peak)
    if args.json:
        print(json.dumps(out, sort_keys=True))
    else:
        if out["quality"]:
            print(QualityReport.from_dict(out["quality"]).summary())
        if args.replay:
            print(
                f"  replay: final lid angle {out['replay_final_angle_deg']:.1f} deg "
                f"(max {out['replay_max_angle_deg']:.1f}, demo {math.degrees(demo.object_angle[-1]):.1f})"
            )
    return 0
