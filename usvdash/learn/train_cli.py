"""``usvdash train MODEL --data SPEC... --out DIR``: train a tracker here (torch, the ``train`` extra).

    usvdash train siamfc --data synth:sequences=64,seed=1 --val otb:PATH --out runs/siamfc
    usvdash train siamfc ... --resume        # continues from DIR/checkpoints/last.pt

SPEC: ``synth:sequences=N,seed=S[,frames=F,sea=..,visibility=..,distractors=..]`` (made on the fly),
``otb:PATH``, ``got10k:PATH`` or a bare PATH (docs/learning.md). Without ``--val`` a seeded part of
the ``--data`` sequences is held out.
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path
from typing import Any

from usvdash.errors import ConfigError
from usvdash.learn import TORCH_HINT
from usvdash.learn.registry import BUILTIN, TRAINABLE


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("model", metavar="MODEL", help=f"model to train: {', '.join(BUILTIN)}")
    parser.add_argument("--data", nargs="+", action="extend", default=[], metavar="SPEC",
                        help="training sources (repeatable): synth:sequences=N,seed=S[,...], otb:PATH, PATH")
    parser.add_argument("--val", nargs="+", action="extend", default=[], metavar="SPEC",
                        help="validation sources, held out of training (default: part of --data)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
    parser.add_argument("--epochs", type=int, default=5)
    parser.add_argument("--pairs-per-epoch", type=int, default=1000)
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--lr", type=float, default=1e-2, help="initial learning rate (SGD, momentum 0.9)")
    parser.add_argument("--lr-final", type=float, default=1e-4, help="learning rate at the last step (log decay)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    parser.add_argument("--resume", action="store_true", help="continue from DIR/checkpoints/last.pt")
    parser.add_argument("--workers", type=int, default=0, help="DataLoader worker processes (0: in this one)")
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    parser.add_argument("--val-fraction", type=float, default=0.2,
                        help="share of --data sequences held out when --val is not given")
    parser.add_argument("--val-max-frames", type=int, default=0,
                        help="validate on the first N frames of each held-out sequence (0: all)")
    parser.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                        help="model setting, e.g. width=0.5 (siamfc: width, radius_px, shift_px, ...)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bars")


def _params(items: list[str]) -> dict[str, Any]:
    import yaml

    out: dict[str, Any] = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise ConfigError(f"--param {item!r} must be KEY=VALUE")
        out[key.strip()] = yaml.safe_load(value)
    return out


def torch_installed() -> bool:
    return importlib.util.find_spec("torch") is not None


def run(args: argparse.Namespace) -> int:
    TRAINABLE.spec(args.model)  # unknown names list the choices before anything heavy
    if not torch_installed():
        raise ConfigError(f"training needs torch, which is not installed: {TORCH_HINT}")
    reason = TRAINABLE.available()[args.model]
    if reason:
        raise ConfigError(f"model '{args.model}' cannot be trained here: {reason}")
    from usvdash.learn.train import TrainConfig, train

    cfg = TrainConfig(
        model=args.model, data=tuple(args.data), val=tuple(args.val), out=Path(args.out), epochs=args.epochs,
        pairs_per_epoch=args.pairs_per_epoch, batch_size=args.batch_size, lr=args.lr, lr_final=args.lr_final,
        seed=args.seed, device=args.device, workers=args.workers, threads=args.threads,
        val_fraction=args.val_fraction, val_max_frames=args.val_max_frames, params=_params(args.param),
    )
    history = train(cfg, resume=args.resume, progress=not args.no_progress)
    last = history["epochs"][-1]
    print(f"train {args.model}: {len(history['epochs'])} epochs, validation AUC {last['val_auc']:.1f}; "
          f"model in {cfg.out / 'export'}")
    return 0
