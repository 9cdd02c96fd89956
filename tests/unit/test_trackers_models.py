"""Model registry and `usvdash models`: cache folder, verify, fetch from a real local HTTP server."""

from __future__ import annotations

import argparse
import dataclasses
import http.server
import os
import shutil
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from usvdash.errors import ModelFileCorrupt, UnknownNameError
from usvdash.pipeline.trackers import models, models_cli

SHARED = Path(os.environ["USVDASH_MODEL_DIR"])
NAME = "nanotrack_v3_head.onnx"


def test_cache_folder(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("USVDASH_MODEL_DIR", str(tmp_path / "m"))
    assert models.model_dir() == tmp_path / "m"
    monkeypatch.delenv("USVDASH_MODEL_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert models.model_dir() == tmp_path / "cache" / "usvdash" / "models"


def test_lookup_order_env_then_cache_then_package(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from usvdash.models import PACKAGED_DIR

    monkeypatch.setenv("USVDASH_MODEL_DIR", str(tmp_path / "m"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert models.search_dirs() == [tmp_path / "m", tmp_path / "cache" / "usvdash" / "models", PACKAGED_DIR]
    # Neither folder exists: the packaged copies of NanoTrack v2 and VitTrack are found and verified.
    for name in ("nanotrack_v2_backbone.onnx", "nanotrack_v2_head.onnx", "vittrack.onnx"):
        assert models.model_path(name) == PACKAGED_DIR / name
    assert "missing (looked in" in (models.status(NAME) or "")
    # The first copy found decides: a good one wins over the packaged one, a corrupt one is refused.
    (tmp_path / "m").mkdir()
    shutil.copy(PACKAGED_DIR / "vittrack.onnx", tmp_path / "m" / "vittrack.onnx")
    assert models.model_path("vittrack.onnx") == tmp_path / "m" / "vittrack.onnx"
    (tmp_path / "m" / "nanotrack_v2_head.onnx").write_bytes(b"garbage")
    assert "is corrupt" in (models.status("nanotrack_v2_head.onnx") or "")


def test_packaged_manifest_matches_the_files() -> None:
    from usvdash.models import PACKAGED_DIR

    lines = (PACKAGED_DIR / "SHA256SUMS").read_text().split("\n")
    listed = {line.split()[1]: line.split()[0] for line in lines if line.strip()}
    assert sorted(listed) == sorted(p.name for p in PACKAGED_DIR.glob("*.onnx"))
    for name, digest in listed.items():
        assert models.sha256_of(PACKAGED_DIR / name) == digest and digest in models.MODEL_FILES[name].sha256
    assert (PACKAGED_DIR / "LICENSE-NanoTrack-Apache-2.0.txt").is_file()
    assert (PACKAGED_DIR / "LICENSE-VitTrack-Apache-2.0.txt").is_file()


@pytest.mark.models
def test_registry_matches_the_shared_files() -> None:
    # Files trained here live only in the package (package:// URL; test_packaged_manifest_matches_the_files).
    for spec in (s for s in models.MODEL_FILES.values() if not s.url.startswith("package://")):
        assert spec.url.startswith("https://") and spec.licence in ("Apache-2.0", "MIT")
        assert models.sha256_of(SHARED / spec.name) in spec.sha256
        assert models.status(spec.name) is None


@pytest.fixture()
def server(tmp_path: Path) -> Iterator[tuple[str, Path]]:
    """A real HTTP server on 127.0.0.1 serving ``tmp_path/www``."""
    www = tmp_path / "www"
    www.mkdir()

    class Handler(http.server.SimpleHTTPRequestHandler):
        def __init__(self, *a, **kw):  # type: ignore[no-untyped-def]
            super().__init__(*a, directory=str(www), **kw)

        def log_message(self, *args: object) -> None:
            pass

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}", www
    httpd.shutdown()
    httpd.server_close()
    thread.join()


def _point_at(monkeypatch: pytest.MonkeyPatch, url: str) -> None:
    spec = dataclasses.replace(models.MODEL_FILES[NAME], url=f"{url}/{NAME}")
    monkeypatch.setitem(models.MODEL_FILES, NAME, spec)


@pytest.mark.models
def test_fetch_downloads_and_verifies(
    server: tuple[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    url, www = server
    shutil.copy(SHARED / NAME, www / NAME)
    _point_at(monkeypatch, url)
    cache = tmp_path / "cache"
    monkeypatch.setenv("USVDASH_MODEL_DIR", str(cache))
    assert "missing" in (models.status(NAME) or "")
    seen: list[int] = []
    path = models.fetch(NAME, progress=lambda done, total: seen.append(done))
    assert path == cache / NAME and models.status(NAME) is None
    assert seen[-1] == (SHARED / NAME).stat().st_size
    assert not list(cache.glob("*.part"))


@pytest.mark.models
def test_corrupt_download_leaves_nothing(
    server: tuple[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    url, www = server
    (www / NAME).write_bytes(b"not an onnx file")
    _point_at(monkeypatch, url)
    monkeypatch.setenv("USVDASH_MODEL_DIR", str(tmp_path / "cache"))
    with pytest.raises(ModelFileCorrupt, match="has sha256 .* expected"):
        models.fetch(NAME)
    assert not (tmp_path / "cache" / NAME).exists()
    assert not list((tmp_path / "cache").glob("*"))


def _cli(*argv: str) -> int:
    parser = argparse.ArgumentParser()
    models_cli.add_arguments(parser)
    return models_cli.run(parser.parse_args(list(argv)))


@pytest.mark.models
def test_cli_list_verify_fetch(server: tuple[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                               capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("USVDASH_MODEL_DIR", str(SHARED))  # restored after --dir changes it
    assert _cli("verify") == 0
    assert capsys.readouterr().out.count("ok (sha256 matches)") == len(models.MODEL_FILES)
    assert _cli("list") == 0
    assert capsys.readouterr().out.count(" ok ") == len(models.MODEL_FILES)
    empty = tmp_path / "empty"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert _cli("verify", "--dir", str(empty), "nanotrack3") == 1
    assert "nanotrack_v3_head.onnx missing" in capsys.readouterr().out
    assert _cli("verify", "--dir", str(empty), "vittrack") == 0  # the packaged copy
    url, www = server
    shutil.copy(SHARED / NAME, www / NAME)
    _point_at(monkeypatch, url)
    assert _cli("fetch", "--dir", str(empty), NAME) == 0
    assert _cli("verify", "--dir", str(empty), NAME) == 0
    with pytest.raises(UnknownNameError, match="model file or tracker 'foo' unknown"):
        _cli("verify", "foo")
    (www / NAME).write_bytes(b"garbage")
    capsys.readouterr()
    assert _cli("fetch", "--force", "--dir", str(empty), NAME) == 1
    out = capsys.readouterr().out
    assert f"{NAME}: FAILED" in out and "sha256" in out


@pytest.mark.models
def test_cli_fetch_tries_every_file(server: tuple[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    """One unreachable file does not stop the others: each is tried and reported."""
    monkeypatch.setenv("USVDASH_MODEL_DIR", str(SHARED))  # restored after --dir changes it
    url, www = server
    shutil.copy(SHARED / NAME, www / NAME)
    _point_at(monkeypatch, url)
    backbone = "nanotrack_v3_backbone.onnx"  # not served: 404
    monkeypatch.setitem(models.MODEL_FILES, backbone,
                        dataclasses.replace(models.MODEL_FILES[backbone], url=f"{url}/{backbone}"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    rc = _cli("fetch", "--dir", str(tmp_path / "dl"), backbone, NAME)
    out = capsys.readouterr()
    assert rc == 1
    assert f"{backbone}: FAILED: cannot download" in out.out
    assert f"{NAME}: saved to" in out.out and (tmp_path / "dl" / NAME).is_file()
    assert "1 of 2 model files not fetched" in out.err
