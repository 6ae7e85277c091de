"""study --ray moves campaign folders as tar archives: what comes back replaces what the
study held, file by file, and an archive cannot write outside the study folder."""
import io
import tarfile

import pytest

from cli.study_ray import install, pack


def test_a_returned_campaign_replaces_the_held_files_and_leaves_nothing_behind(tmp_path):
    held, actor = tmp_path / "study", tmp_path / "actor"
    for root, store, bags in ((held, b"old", ["a.mcap"]), (actor, b"new", ["a.mcap", "b.mcap"])):
        camp = root / "campaigns" / "c1" / "bags"
        camp.mkdir(parents=True)
        (camp.parent / "campaign.sqlite").write_bytes(store)
        for b in bags:
            (camp / b).write_bytes(store + b.encode())
    (held / "manifest.json").write_text("{}")
    install(pack(actor, [actor / "campaigns" / "c1"]), held)
    c1 = held / "campaigns" / "c1"
    assert (c1 / "campaign.sqlite").read_bytes() == b"new"
    assert sorted(p.name for p in (c1 / "bags").iterdir()) == ["a.mcap", "b.mcap"]
    assert (c1 / "bags" / "a.mcap").read_bytes() == b"newa.mcap"
    assert (held / "manifest.json").read_text() == "{}"           # the rest is untouched
    assert sorted(p.name for p in held.iterdir()) == ["campaigns", "manifest.json"]


def test_an_archive_that_writes_outside_the_study_is_refused(tmp_path):
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        info = tarfile.TarInfo("../escaped.txt")
        info.size = 2
        tar.addfile(info, io.BytesIO(b"hi"))
    (tmp_path / "study").mkdir()
    with pytest.raises(tarfile.OutsideDestinationError):
        install(buf.getvalue(), tmp_path / "study")
    assert not (tmp_path / "escaped.txt").exists()
    assert not list((tmp_path / "study").iterdir())
