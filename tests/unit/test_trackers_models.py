"""Model registry and `usvdash models`: cache folder, verify, fetch from a real local HTTP server."""

from __future__ import annotations

import argparse
import dataclasses
import http.server
import shutil
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from usvdash.errors import ModelFileCorrupt, UnknownNameError
from usvdash.models import PACKAGED_DIR
from usvdash.pipeline.trackers import models, models_cli

NAME = "nanotrack_v3_head.onnx"


def test_cache_folder(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("USVDASH_MODEL_DIR", str(tmp_path / "m"))
    assert models.model_dir() == tmp_path / "m"
    monkeypatch.delenv("USVDASH_MODEL_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert models.model_dir() == tmp_path / "cache" / "usvdash" / "models"


def test_lookup_order_env_then_cache_then_package(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("USVDASH_MODEL_DIR", str(tmp_path / "m"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert models.search_dirs() == [tmp_path / "m", tmp_path / "cache" / "usvdash" / "models", PACKAGED_DIR]
    # Neither folder exists: the packaged copy of every model file is found and verified.
    for name in models.MODEL_FILES:
        assert models.model_path(name) == PACKAGED_DIR / name
    # An install without the package's copies (a slimmed repackaging) names every folder and the fix.
    monkeypatch.setattr(models, "PACKAGED_DIR", tmp_path / "slim")
    assert "missing (looked in" in (models.status(NAME) or "") and models.FETCH_HINT in (models.status(NAME) or "")
    monkeypatch.undo()
    monkeypatch.setenv("USVDASH_MODEL_DIR", str(tmp_path / "m"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    # The first copy found decides: a good one wins over the packaged one, a corrupt one is refused.
    (tmp_path / "m").mkdir()
    shutil.copy(PACKAGED_DIR / "vittrack.onnx", tmp_path / "m" / "vittrack.onnx")
    assert models.model_path("vittrack.onnx") == tmp_path / "m" / "vittrack.onnx"
    (tmp_path / "m" / "nanotrack_v2_head.onnx").write_bytes(b"garbage")
    assert "is corrupt" in (models.status("nanotrack_v2_head.onnx") or "")


def test_packaged_manifest_matches_the_files() -> None:
    """Every model file the project offers ships in the package, with its sha256 and licence."""
    lines = (PACKAGED_DIR / "SHA256SUMS").read_text().split("\n")
    listed = {line.split()[1]: line.split()[0] for line in lines if line.strip()}
    assert sorted(listed) == sorted(p.name for p in PACKAGED_DIR.glob("*.onnx")) == sorted(models.MODEL_FILES)
    for name, digest in listed.items():
        assert models.sha256_of(PACKAGED_DIR / name) == digest and digest in models.MODEL_FILES[name].sha256
    for licence in ("NanoTrack-Apache-2.0", "VitTrack-Apache-2.0", "LightFC-MIT"):
        assert (PACKAGED_DIR / f"LICENSE-{licence}.txt").is_file()
    notice = (PACKAGED_DIR / "NOTICE.md").read_text()
    for name, digest in listed.items():
        assert f"| {name} |" in notice and digest in notice


def test_registry_names_an_origin_and_a_licence_for_every_file() -> None:
    for spec in models.MODEL_FILES.values():
        assert spec.licence in ("Apache-2.0", "MIT") and models.status(spec.name) is None
        assert spec.url.startswith(("https://", models.PACKAGE_URL))


@pytest.fixture()
def slim_install(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An install whose package carries no model files (a slimmed repackaging): downloads are needed."""
    monkeypatch.setattr(models, "PACKAGED_DIR", tmp_path / "slim-package")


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


@pytest.mark.usefixtures("slim_install")
def test_fetch_downloads_and_verifies(
    server: tuple[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    url, www = server
    shutil.copy(PACKAGED_DIR / NAME, www / NAME)
    _point_at(monkeypatch, url)
    cache = tmp_path / "cache"
    monkeypatch.setenv("USVDASH_MODEL_DIR", str(cache))
    assert "missing" in (models.status(NAME) or "")
    seen: list[int] = []
    path = models.fetch(NAME, progress=lambda done, total: seen.append(done))
    assert path == cache / NAME and models.status(NAME) is None
    assert seen[-1] == (PACKAGED_DIR / NAME).stat().st_size
    assert not list(cache.glob("*.part"))


@pytest.mark.usefixtures("slim_install")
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


def test_cli_list_verify_fetch(server: tuple[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                               capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("USVDASH_MODEL_DIR", str(tmp_path / "own"))  # restored after --dir changes it
    assert _cli("verify") == 0  # the packaged copies
    assert capsys.readouterr().out.count("ok (sha256 matches)") == len(models.MODEL_FILES)
    assert _cli("list") == 0
    assert capsys.readouterr().out.count(" ok ") == len(models.MODEL_FILES)
    monkeypatch.setattr(models, "PACKAGED_DIR", tmp_path / "slim-package")
    empty = tmp_path / "empty"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert _cli("verify", "--dir", str(empty), "nanotrack3") == 1
    assert "nanotrack_v3_head.onnx missing" in capsys.readouterr().out
    url, www = server
    shutil.copy(PACKAGED_DIR / NAME, www / NAME)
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


@pytest.mark.usefixtures("slim_install")
def test_cli_fetch_tries_every_file(server: tuple[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    """One unreachable file does not stop the others: each is tried and reported."""
    monkeypatch.setenv("USVDASH_MODEL_DIR", str(tmp_path / "own"))  # restored after --dir changes it
    url, www = server
    shutil.copy(PACKAGED_DIR / NAME, www / NAME)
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
