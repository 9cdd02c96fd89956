"""Training data sources from SPEC strings: synthetic sets made on the fly, real sequence folders.

    synth:sequences=N,seed=S[,frames=F,sea=STATE,visibility=KIND,distractors=K,width=W,height=H]
    otb:PATH          OTB-style sequences (PATH may be one sequence folder)
    got10k:PATH       GOT-10k layout (also the synthetic sets written by ``usvdash dataset synth``)
    PATH              any layout ``usvdash bench`` reads (detected)

A synthetic set is written by ``usvdash dataset synth`` (the simulator's public data-set command,
run as a child process, so this package never imports the simulator) into a cache folder keyed by
the spec; without ``sea``/``visibility``/``distractors`` it cycles through every condition of the
generator (calm, moderate, storm dust, fog, glare, distractors, fast manoeuvre, scale change).
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from usvdash.bench.datasets import READERS, Sequence, load_dataset
from usvdash.errors import ConfigError

SEA_STATES = ("calm", "moderate", "rough")
VISIBILITIES = ("clear", "haze", "fog", "dust")
_SYNTH_INT_FIELDS = {"sequences": (1, 10000), "seed": (0, 2**31 - 1), "frames": (2, 100000),
                     "distractors": (0, 10), "width": (64, 4096), "height": (64, 4096)}
_SYNTH_CHOICES = {"sea": SEA_STATES, "visibility": VISIBILITIES}


@dataclass(frozen=True)
class SynthSpec:
    """A synthetic set made on the fly; None fields keep the generator's condition cycle."""

    sequences: int
    seed: int
    frames: int = 100
    sea: str | None = None
    visibility: str | None = None
    distractors: int | None = None
    width: int | None = None
    height: int | None = None

    def slug(self) -> str:
        """A folder name unique to the spec (same spec, same folder: the set is made once)."""
        text = repr(self)
        return f"synth-n{self.sequences}-s{self.seed}-f{self.frames}-{hashlib.sha1(text.encode()).hexdigest()[:8]}"


@dataclass(frozen=True)
class FolderSpec:
    """Sequences read from a folder with ``usvdash bench``'s readers."""

    path: Path
    layout: str = "auto"


SourceSpec = SynthSpec | FolderSpec


def parse_spec(text: str, *, option: str = "--data") -> SourceSpec:
    """``synth:...``, ``otb:PATH``, ``got10k:PATH`` (any bench layout) or a bare ``PATH``.

    Raises ConfigError naming the option, the field and what is allowed.
    """
    kind, sep, rest = text.partition(":")
    if sep and kind == "synth":
        return _parse_synth(rest, text, option)
    if sep and kind in READERS:
        if not rest:
            raise ConfigError(f"{option} {text!r}: '{kind}:' needs a folder path after the colon")
        return FolderSpec(Path(rest).expanduser(), kind)
    if sep and len(kind) > 1 and "/" not in kind and not Path(text).exists():
        raise ConfigError(f"{option} {text!r}: source kind '{kind}' unknown; choose one of: "
                          f"synth, {', '.join(READERS)}, or a folder path")
    return FolderSpec(Path(text).expanduser())


def _parse_synth(rest: str, text: str, option: str) -> SynthSpec:
    values: dict[str, int | str] = {}
    allowed = [*_SYNTH_INT_FIELDS, *_SYNTH_CHOICES]
    for item in filter(None, rest.split(",")):
        key, eq, value = (s.strip() for s in item.partition("="))
        if not eq or not key:
            raise ConfigError(f"{option} {text!r}: field {item!r} must be key=value")
        if key in values:
            raise ConfigError(f"{option} {text!r}: field '{key}' given twice")
        if key in _SYNTH_CHOICES:
            if value not in _SYNTH_CHOICES[key]:
                raise ConfigError(f"{option} {text!r}: field '{key}' must be one of "
                                  f"{', '.join(_SYNTH_CHOICES[key])}, got {value!r}")
            values[key] = value
        elif key in _SYNTH_INT_FIELDS:
            lo, hi = _SYNTH_INT_FIELDS[key]
            try:
                number = int(value)
            except ValueError:
                raise ConfigError(f"{option} {text!r}: field '{key}' must be an integer, got {value!r}") from None
            if not lo <= number <= hi:
                raise ConfigError(f"{option} {text!r}: field '{key}' must be in {lo}..{hi}, got {number}")
            values[key] = number
        else:
            raise ConfigError(f"{option} {text!r}: field '{key}' unknown; choose from: {', '.join(allowed)}")
    for key in ("sequences", "seed"):
        if key not in values:
            raise ConfigError(f"{option} {text!r}: field '{key}' is needed (synth:sequences=N,seed=S)")
    return SynthSpec(**values)  # type: ignore[arg-type]


def synth_command(spec: SynthSpec, folder: Path) -> list[str]:
    """The ``usvdash dataset synth`` command line that writes ``spec`` into ``folder``."""
    cmd = [sys.executable, "-m", "usvdash", "dataset", "synth", "--out", str(folder),
           "--sequences", str(spec.sequences), "--frames", str(spec.frames), "--seed", str(spec.seed)]
    for key in ("sea", "visibility", "distractors", "width", "height"):
        value = getattr(spec, key)
        if value is not None:
            cmd += [f"--{key}", str(value)]
    return cmd


def materialise(spec: SourceSpec, cache_dir: Path) -> list[Sequence]:
    """The sequences of ``spec``; a synthetic set is rendered into ``cache_dir`` once, then reused."""
    if isinstance(spec, FolderSpec):
        return list(load_dataset(spec.path, spec.layout).sequences)
    folder = cache_dir / spec.slug()
    done = folder / "spec.txt"
    if not (done.is_file() and done.read_text().strip() == repr(spec)):
        folder.mkdir(parents=True, exist_ok=True)
        result = subprocess.run(synth_command(spec, folder), capture_output=True, text=True, check=False)
        if result.returncode != 0:
            raise ConfigError(f"synthetic set {spec} could not be made: {result.stderr.strip()[-800:]}")
        done.write_text(repr(spec) + "\n")
    return list(load_dataset(folder, "got10k").sequences)


def source_label(spec: SourceSpec) -> str:
    """How a source is named in split.json and the model card (no machine paths for synth)."""
    if isinstance(spec, SynthSpec):
        fields = [f"{k}={v}" for k, v in vars(spec).items() if v is not None]
        return "synth:" + ",".join(fields)
    return f"{spec.layout}:{spec.path.name}" if spec.layout != "auto" else spec.path.name
