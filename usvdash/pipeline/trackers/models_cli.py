"""``usvdash models list | fetch | verify``: the tracker model files.

Files are looked for in ``$USVDASH_MODEL_DIR`` (or ``--dir``), the user cache, then the package's own
copies (every model file). ``fetch`` is for updates (``--force``) and slimmed installs; it tries every
named file and reports each, and exits 1 when any could not be fetched.
"""

from __future__ import annotations

import argparse
import sys

from usvdash.errors import ModelFileCorrupt, check_choice
from usvdash.pipeline.trackers import models


def add_arguments(parser: argparse.ArgumentParser) -> None:
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    for action, help_text in (
        ("list", "list the model files, their state, size, licence and origin"),
        ("fetch", ("download missing (or, with --force, all named) files and check their sha256; "
                   "tries every file and reports each")),
        ("verify", "check the cached files' sha256; exit 1 if any is missing or corrupt"),
    ):
        sub = actions.add_parser(action, help=help_text, description=help_text)
        sub.add_argument("names", nargs="*", metavar="NAME",
                         help="model file or tracker names (default: all)")
        sub.add_argument("--dir", help="model cache folder "
                         "(default: $USVDASH_MODEL_DIR or ~/.cache/usvdash/models)")
        if action == "fetch":
            sub.add_argument("--force", action="store_true", help="download even if a good copy exists")


def run(args: argparse.Namespace) -> int:
    if args.dir:
        import os

        os.environ["USVDASH_MODEL_DIR"] = args.dir
    names = _expand(args.names) or list(models.MODEL_FILES)
    if args.action == "list":
        return _list(names)
    if args.action == "verify":
        return _verify(names)
    return _fetch(names, force=getattr(args, "force", False))


def _expand(names: list[str]) -> list[str]:
    """Model file names; a tracker name (``nanotrack``) stands for the files it needs."""
    from usvdash.pipeline.trackers.registry import BUILTIN

    out: list[str] = []
    for name in names:
        if name in BUILTIN and BUILTIN[name].needs:
            out.extend(BUILTIN[name].needs)
        else:
            choices = [*models.MODEL_FILES, *(n for n, s in BUILTIN.items() if s.needs)]
            check_choice("model file or tracker", name, choices)
            out.append(name)
    return list(dict.fromkeys(out))


def _list(names: list[str]) -> int:
    print(f"model folders, first match wins: {', '.join(str(d) for d in models.search_dirs())}")
    for name in names:
        spec = models.MODEL_FILES[name]
        path, reason = models.locate(name)
        state = "ok" if path else ("corrupt" if reason and "corrupt" in reason else "missing")
        where = str(path.parent) if path else spec.url
        print(f"{name:28s} {state:8s} {spec.size_bytes / 1e6:6.2f} MB  {spec.licence:11s} {where}")
    return 0


def _verify(names: list[str]) -> int:
    bad = 0
    for name in names:
        path, reason = models.locate(name)
        print(f"{name}: {reason}" if path is None else f"{name}: ok (sha256 matches) in {path.parent}")
        bad += reason is not None
    return 1 if bad else 0


def _fetch(names: list[str], *, force: bool) -> int:
    """Every file is tried; each gets one line (saved, present, or why not); 1 when any failed."""
    from tqdm import tqdm

    failed: list[str] = []
    for name in names:
        found, _ = models.locate(name)
        if not force and found is not None:
            print(f"{name}: already present and verified in {found.parent}")
            continue
        spec = models.MODEL_FILES[name]
        with tqdm(total=spec.size_bytes, unit="B", unit_scale=True, desc=name, file=sys.stderr, leave=False) as bar:

            def progress(done: int, total: int, bar: tqdm = bar) -> None:
                bar.total = total
                bar.update(done - bar.n)

            try:
                path = models.fetch(name, force=force, progress=progress)
            except ModelFileCorrupt as exc:
                failed.append(name)
                print(f"{name}: FAILED: {exc}")
                continue
            except OSError as exc:
                failed.append(name)
                print(f"{name}: FAILED: cannot download from {spec.url}: {exc} (offline? any copy already "
                      f"found stays in use)")
                continue
        print(f"{name}: saved to {path}")
    if failed:
        print(f"{len(failed)} of {len(names)} model files not fetched: {', '.join(failed)}; "
              "trackers that need them stay off (usvdash models list)", file=sys.stderr)
        return 1
    return 0
