"""``slam-env generate`` (record a simulated dataset) and ``slam-env import`` (convert a real
log into a dataset): the dataset verbs. The file format is described in docs/dataset.md."""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import scenarios
from slam_env import dataset
from slam_env.cli.arguments import (
    REPLACED,
    add_settings_argument,
    declare_paths,
    plain_help,
    print_and_log,
    seed,
    written,
)
from slam_env.dataset import replay
from slam_env.dataset.importers import gutmann, mrclam
from slam_env.dataset.importers.mrclam_models import (
    NO_RANGE_BIAS,
    RAW_COMMANDS,
    read_importer_model,
)
from slam_env.errors import DatasetError
from slam_env.experiments.parameters import read_parameters_file
from slam_env.viz.flags import add_rerun_args


def register(subparsers: argparse._SubParsersAction) -> None:
    generate = subparsers.add_parser(
        "generate",
        help="record a simulated dataset (an .npz file)",
        description="Run a scenario under its autopilot and save the whole episode, with full "
        "ground truth, as a dataset file (atomic write; the same seed gives the same file).",
    )
    generate.add_argument(
        "--scenario", required=True, metavar="NAME_OR_PATH", help="shipped name or TOML path"
    )
    generate.add_argument("--seed", required=True, type=seed, metavar="N", help="episode seed")
    generate.add_argument(
        "--output", required=True, metavar="FILE", help=f"the dataset to write (.npz; {REPLACED})"
    )
    add_settings_argument(
        generate,
        "--set",
        dest="overrides",
        help="a scenario override, e.g. sensor.misidentification_rate=0.1 (repeatable; VALUE is a "
        "number, true/false, another TOML value, or else the text itself); the dataset embeds "
        "the result",
    )
    generate.add_argument(
        "--commands",
        metavar="FILE.npz",
        help="drive the robot with the recorded commands (actions) of this imported log, at its "
        "step length and for its duration, in its arena with its landmarks (a "
        "differential-drive scenario such as mrclam); default: the scenario's autopilot. "
        "--set applies after the log's arena (--set max_episode_steps=N: a prefix)",
    )
    generate.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    add_rerun_args(generate)
    generate.set_defaults(func=_generate)
    declare_paths(generate, outputs=("output", "save"), inputs=("scenario", "commands"))

    importer = subparsers.add_parser(
        "import",
        help="convert a real recorded log into a dataset",
        description="Convert a real recorded log into a dataset file (atomic write).",
    )
    formats = importer.add_subparsers(dest="log_format", required=True, metavar="FORMAT")
    mrclam_parser = formats.add_parser(
        "mrclam",
        help="one robot of a UTIAS MRCLAM directory",
        description=plain_help(mrclam.__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    mrclam_parser.add_argument("directory", metavar="DIR", help="the MRCLAM dataset directory")
    mrclam_parser.add_argument("--robot", required=True, type=int, metavar="N", help="1 to 5")
    _add_output_argument(mrclam_parser)
    mrclam_parser.add_argument(
        "--dt",
        type=float,
        default=mrclam.DEFAULT_DT,
        metavar="S",
        help=f"step length [s] (default {mrclam.DEFAULT_DT:g})",
    )
    mrclam_parser.add_argument(
        "--max-gap",
        type=float,
        default=mrclam.DEFAULT_MAX_GAP,
        metavar="S",
        help=f"longest Vicon gap [s] interpolated across (default {mrclam.DEFAULT_MAX_GAP:g})",
    )
    mrclam_parser.add_argument(
        "--max-detections",
        type=int,
        metavar="K",
        help="cap on detections per step (default: as many as the busiest step has)",
    )
    mrclam_parser.add_argument(
        "--raw",
        action="store_true",
        help="the commands as logged (no lag, no gains, held across gaps) and the ranges as "
        "recorded: what slam-env calibrate fits the importer's model from",
    )
    mrclam_parser.add_argument(
        "--model",
        metavar="FILE.json",
        help="the command and range model of a slam-env calibrate --json file "
        "(importer_model) instead of the importer's calibrated defaults",
    )
    mrclam_parser.add_argument(
        "--params-file",
        metavar="FILE.toml",
        help="the dataset's estimator defaults: [estimators.<name>] tables (slam-env "
        "calibrate --output) instead of the importer's own",
    )
    mrclam_parser.add_argument("--quiet", action="store_true", help="no summary")
    mrclam_parser.set_defaults(func=_import_mrclam)
    declare_paths(mrclam_parser, outputs=("output",), inputs=("directory", "model", "params_file"))

    gutmann_parser = formats.add_parser(
        "gutmann",
        help="a Gutmann AIBO log (dlog.dat)",
        description=plain_help(gutmann.__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    gutmann_parser.add_argument("log", metavar="LOG", help="the log file")
    _add_output_argument(gutmann_parser)
    gutmann_parser.add_argument(
        "--scenario", default="gutmann", metavar="NAME_OR_PATH", help="the field's scenario"
    )
    gutmann_parser.add_argument(
        "--mark-sequence",
        type=_indices,
        metavar="I,J,...",
        help="marked point indices the marks visit in order (cycled; default: the "
        "scenario pilot's waypoint route)",
    )
    gutmann_parser.add_argument(
        "--mapping",
        choices=gutmann.MAPPINGS,
        default="reader",
        help="how a colour pair names a pole (default: the reader's table)",
    )
    gutmann_parser.add_argument(
        "--dt", type=float, metavar="S", help="nominal step length [s] (default: the scenario's dt)"
    )
    gutmann_parser.add_argument("--quiet", action="store_true", help="no summary")
    gutmann_parser.set_defaults(func=_import_gutmann)
    declare_paths(gutmann_parser, outputs=("output",), inputs=("log", "scenario"))


def _add_output_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--output", required=True, metavar="FILE", help=f"the dataset to write (.npz; {REPLACED})"
    )


def _indices(text: str) -> list[int]:
    try:
        return [int(item) for item in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}"
        ) from None


def _generate(args: argparse.Namespace) -> int:
    scenario = scenarios.load(args.scenario)
    progress = False if args.quiet else None
    started = time.perf_counter()
    if args.commands:
        log = dataset.load(args.commands)
        recorded = replay.replay(
            scenario, log, args.seed, overrides=dict(args.overrides or {}), progress=progress
        )
    else:
        if args.overrides:
            scenario = scenario.with_overrides(dict(args.overrides))
        recorded = dataset.record(scenario, args.seed, progress=progress)
    elapsed = time.perf_counter() - started
    recorded.save(args.output)
    summary = f"{recorded.describe()}; recorded in {elapsed:.2f} s\n{written(args, 'output')}"
    if recorded.dropped_detections:
        summary += (
            f"\nnote: {recorded.dropped_detections:,} detections were dropped: the camera saw "
            f"more in a step than sensor.max_detections = {recorded.max_detections} slots hold "
            "(raise it with --set sensor.max_detections=N)"
        )
    print_and_log(
        args,
        "" if args.quiet else summary,
        lambda viewer, recording: viewer.log_dataset(
            recorded, recording=recording, send_blueprint=True
        ),
    )
    return 0


def _import_mrclam(args: argparse.Namespace) -> int:
    if args.raw and args.model:
        raise DatasetError("--raw and --model: give one of them")
    if args.raw:
        models = {"commands": RAW_COMMANDS, "range_bias": NO_RANGE_BIAS}
    elif args.model:
        models = read_importer_model(args.model)
    else:
        models = {}
    tables = read_parameters_file(args.params_file) if args.params_file else None
    return _import(
        args,
        lambda: mrclam.import_mrclam(
            args.directory,
            args.robot,
            dt=args.dt,
            max_gap=args.max_gap,
            max_detections=args.max_detections,
            estimator_defaults=tables,
            **models,
        ),
        _mrclam_counts,
    )


def _import_gutmann(args: argparse.Namespace) -> int:
    return _import(
        args,
        lambda: gutmann.import_gutmann(
            args.log,
            scenario=args.scenario,
            mark_sequence=args.mark_sequence,
            mapping=args.mapping,
            dt=args.dt,
        ),
        _gutmann_counts,
    )


def _import(
    args: argparse.Namespace,
    importer: Callable[[], dataset.Dataset],
    counts: Callable[[dataset.Dataset], str],
) -> int:
    """Run ``importer``, save its dataset to ``--output`` and, unless ``--quiet``, say what
    was imported (``counts`` of it) and how long it took."""
    started = time.perf_counter()
    imported = importer()
    elapsed = time.perf_counter() - started
    imported.save(args.output)
    if not args.quiet:
        print(imported.describe())
        print(f"{counts(imported)}; import {elapsed:.2f} s")
        print(written(args, "output"))
    return 0


def _mrclam_counts(imported: dataset.Dataset) -> str:
    source = imported.source
    counts = source["measurements"]
    gaps = source["gaps"]
    return (
        f"robot {source['robot']}: {len(imported)} steps, {counts['imported']} landmark "
        f"observations imported of {counts['total']} measurements; excluded robot "
        f"barcodes {counts['robot_barcodes_total']} {_per_code(counts['robot_barcodes'])}; "
        f"unknown barcodes {counts['unknown_barcodes_total']} "
        f"{_per_code(counts['unknown_barcodes'])}; dropped before start "
        f"{counts['before_start']}, after end {counts['after_end']}, over the cap "
        f"{counts['overflow']}; odometry gaps {gaps['count']} ({gaps['seconds']:.1f} s, "
        f"{100 * gaps['fraction_of_time']:.1f}% of the time, longest {gaps['longest']:.2f} s, "
        f"in {gaps['steps_with_gap']} steps)"
    )


def _gutmann_counts(imported: dataset.Dataset) -> str:
    source = imported.source
    unidentified = source["unidentified_colour_pairs"]
    return (
        f"{source['obs_lines']} steps, {source['detections']} detections "
        f"({sum(unidentified.values())} of unknown colour pairs {_per_code(unidentified)}), "
        f"{source['marks']} marks ({source['repeated_marks']} repeated)"
    )


def _per_code(counts: dict[str, int]) -> str:
    if not counts:
        return "(none)"
    return "(" + ", ".join(f"{code}: {n}" for code, n in counts.items()) + ")"
