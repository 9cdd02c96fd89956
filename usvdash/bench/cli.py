"""``usvdash bench``: run trackers over data sets and report; ``usvdash bench score``: report only.

    usvdash bench --tracker csrt --tracker nanotrack --dataset PATH [--dataset PATH2] --out DIR
                  [--workers N | --scheduler tcp://HOST:PORT]
    usvdash bench score --results DIR --dataset PATH --out DIR2

The plain form's options sit on the ``bench`` parser and ``score`` is an optional sub-command,
so nothing is ``required=True`` at the argparse level (that would break the other form); the
checks are in ``run`` and raise ConfigError (exit 2) naming the missing option.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from usvdash.bench import results as rf
from usvdash.bench.datasets import READERS, Sequence, load_dataset
from usvdash.bench.metrics import ABSENT_RULES
from usvdash.errors import ConfigError


def _scoring_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--dataset", action="append", default=[], metavar="PATH",
                   help="data set root (OTB, GOT-10k, LaSOT, UAV123, VOT or synthetic), or an MCAP"
                        " recording (its picks, exported as OTB under --out/recordings/); repeatable")
    p.add_argument("--layout", default="auto", choices=["auto", *READERS],
                   help="data set layout (default: detected)")
    p.add_argument("--out", metavar="DIR", help="output folder (report; for a run also results/)")
    p.add_argument("--absent", default="pytracking", choices=ABSENT_RULES,
                   help="rule for frames without a valid target box (default: pytracking's)")
    p.add_argument("--got10k", action="store_true", help="also report GOT-10k AO, SR0.5, SR0.75")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--tracker", action="append", default=[], metavar="NAME",
                        help="tracker registry name (repeatable)")
    _scoring_options(parser)
    parser.add_argument("--workers", type=int, default=1,
                        help="Dask LocalCluster workers (default 1; 0 = in this process, no Dask)")
    parser.add_argument("--scheduler", metavar="URL", help="existing Dask scheduler, tcp://HOST:PORT")
    parser.add_argument("--processes", action="store_true",
                        help="LocalCluster workers as processes (default: threads)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    sub = parser.add_subparsers(dest="bench_command", metavar="{score}")
    score = sub.add_parser("score", help="score existing result files (pytracking text format)",
                           description="Score results/<tracker>/<seq>.txt from any tool.")
    score.add_argument("--results", required=True, metavar="DIR",
                       help="folder of <tracker>/<seq>.txt (or a run folder holding results/)")
    score.add_argument("--tracker", action="append", default=[], metavar="NAME",
                       help="score only these trackers (default: every folder)")
    _scoring_options(score)


def _sequences(args: argparse.Namespace) -> list[Sequence]:
    if not args.dataset:
        raise ConfigError("--dataset PATH is needed (at least one)")
    seqs: list[Sequence] = []
    for path in args.dataset:
        if str(path).endswith(".mcap"):  # a recording: its picks become OTB sequences under --out
            from usvdash.recording.export import export_otb

            folder = Path(args.out) / "recordings" / Path(path).stem
            export_otb(Path(path), folder)
            seqs += load_dataset(folder, "otb").sequences
            continue
        seqs += load_dataset(path, args.layout).sequences
    return seqs


def _failures(results_root: Path, trackers: list[str], seqs: list[Sequence]) -> dict[str, list[str]]:
    return {t: [s.name for s in seqs if rf.failed_file(results_root, t, s.name).is_file()] for t in trackers}


def _report(results_root: Path, seqs: list[Sequence], trackers: list[str] | None,
            args: argparse.Namespace) -> int:
    from usvdash.bench.report import markdown_table, write_report
    from usvdash.bench.scoring import evaluate

    evaluation = evaluate(results_root, seqs, trackers, absent=args.absent, with_got10k=args.got10k)
    names = [t.name for t in evaluation.trackers] + list(evaluation.dropped_trackers)
    paths = write_report(evaluation, Path(args.out), _failures(results_root, names, seqs))
    from usvdash.bench import reliability

    section = reliability.write(results_root, seqs, [t.name for t in evaluation.trackers], Path(args.out))
    if section:
        with paths["markdown"].open("a") as fh:
            fh.write("\n" + section)
    print(markdown_table(evaluation))
    print(f"report: {paths['markdown']} ({paths['html'].name}, summary.json, plots)")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.out is None:  # before the settings load: refused at once
        raise ConfigError("--out DIR is needed")
    from usvdash.config import load_settings

    load_settings(args.config)  # validates --config; the benchmark has no settings section yet
    seqs = _sequences(args)
    if args.bench_command == "score":
        from usvdash.bench.scoring import resolve_results_root

        return _report(resolve_results_root(Path(args.results)), seqs, args.tracker or None, args)

    from usvdash.bench.runner import check_tracker_names, run_benchmark

    if not args.tracker:
        raise ConfigError("--tracker NAME is needed (repeatable), or use 'usvdash bench score'")
    check_tracker_names(args.tracker)
    out = Path(args.out)
    report = run_benchmark(args.tracker, seqs, out, workers=args.workers, scheduler=args.scheduler,
                           processes=args.processes, progress=not args.no_progress)
    print(f"bench: {len(report.done)} sequence runs done, {len(report.skipped)} already finished, "
          f"{len(report.failed)} failed in {report.wall_s:.1f} s", file=sys.stderr)
    for (tracker, seq), path in report.failed.items():
        print(f"  failed: {tracker} on {seq} (traceback: {path})", file=sys.stderr)
    return _report(out / "results", seqs, args.tracker, args)
