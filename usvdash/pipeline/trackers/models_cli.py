"""``usvdash models list | fetch | verify``: the tracker model files in the cache folder."""

from __future__ import annotations

import argparse
import sys

from usvdash.errors import ConfigError, ModelFileCorrupt, check_choice
from usvdash.pipeline.trackers import models


def add_arguments(parser: argparse.ArgumentParser) -> None:
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    for action, help_text in (
        ("list", "list the model files, their state, size, licence and origin"),
        ("fetch", "download missing (or, with --force, all named) files and check their sha256"),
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
    print(f"model folder: {models.model_dir()}")
    for name in names:
        spec = models.MODEL_FILES[name]
        state = models.status(name) or "ok"
        state = "ok" if state == "ok" else ("corrupt" if "corrupt" in state else "missing")
        print(f"{name:28s} {state:8s} {spec.size_bytes / 1e6:6.2f} MB  {spec.licence:11s} {spec.url}")
    return 0


def _verify(names: list[str]) -> int:
    bad = 0
    for name in names:
        reason = models.status(name)
        print(f"{name}: {reason or 'ok (sha256 matches)'}")
        bad += reason is not None
    return 1 if bad else 0


def _fetch(names: list[str], *, force: bool) -> int:
    from tqdm import tqdm

    for name in names:
        if not force and models.status(name) is None:
            print(f"{name}: already present and verified")
            continue
        spec = models.MODEL_FILES[name]
        with tqdm(total=spec.size_bytes, unit="B", unit_scale=True, desc=name, file=sys.stderr) as bar:

            def progress(done: int, total: int, bar: tqdm = bar) -> None:
                bar.total = total
                bar.update(done - bar.n)

            try:
                path = models.fetch(name, force=force, progress=progress)
            except ModelFileCorrupt as exc:
                raise ConfigError(str(exc)) from None
            except OSError as exc:
                raise ConfigError(f"cannot download {name} from {spec.url}: {exc}") from None
        print(f"{name}: saved to {path}")
    return 0
