"""Output folders: what ``--out`` and ``--overwrite`` accept, refuse and clear."""

import os
from pathlib import Path

import pytest

from forcer.errors import ForcerError, OutputDirError
from forcer.organizer.outdir import MARKER, check_out_dir, prepare_out_dir


def _refused(path, overwrite=False):
    with pytest.raises(OutputDirError) as info:
        check_out_dir(path, overwrite)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    return message


def test_the_error_is_a_forcer_error():
    assert issubclass(OutputDirError, ForcerError)


def test_a_new_folder_is_created_with_its_parents_and_marked(tmp_path):
    out = tmp_path / "a" / "b"
    assert check_out_dir(out, False) == out and not out.exists()     # the check changes nothing
    assert prepare_out_dir(str(out), False) == out
    assert (out / MARKER).is_file() and [p.name for p in out.iterdir()] == [MARKER]


def test_an_existing_file_is_refused_even_with_overwrite(tmp_path):
    out = tmp_path / "summary.json"
    out.write_text("{}")
    for overwrite in (False, True):
        assert "is an existing file" in _refused(out, overwrite)
    assert out.read_text() == "{}"


def test_a_path_under_a_file_is_refused(tmp_path):
    (tmp_path / "notes").write_text("x")
    message = _refused(tmp_path / "notes" / "run" / "deeper", overwrite=True)
    assert f"is under a file ({tmp_path / 'notes'})" in message


def test_an_unwritable_folder_is_refused(tmp_path, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            # Root may write anywhere, so the mode alone proves nothing: make os.access answer
            # as it would for an ordinary user, for this one folder only.
            real_access = os.access
            monkeypatch.setattr(os, "access", lambda p, mode, **kw: not (
                Path(p) == locked and mode & os.W_OK) and real_access(p, mode, **kw))
        assert "is not writable" in _refused(locked)
        # A folder that does not exist yet is judged by its nearest existing ancestor.
        message = _refused(locked / "new" / "run")
        assert f"is not writable ({locked})" in message
        check_out_dir(tmp_path / "elsewhere", False)                 # other folders still pass
    finally:
        locked.chmod(0o700)


def test_a_non_empty_folder_needs_overwrite(tmp_path):
    out = tmp_path / "run"
    prepare_out_dir(out, False)
    (out / "summary.json").write_text("{}")
    message = _refused(out)
    assert message.endswith("exists and is not empty; pass --overwrite to replace it, "
                            "or choose another --out")
    with pytest.raises(OutputDirError):
        prepare_out_dir(out, False)
    assert (out / "summary.json").read_text() == "{}"


def test_an_empty_existing_folder_is_accepted_without_overwrite(tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    assert prepare_out_dir(out, False) == out
    assert (out / MARKER).is_file()


def test_overwrite_clears_everything_old_in_a_forcer_folder(tmp_path):
    out = tmp_path / "run"
    prepare_out_dir(out, False)
    (out / "summary.json").write_text("{}")
    (out / "linear").mkdir()
    (out / "linear" / "history.csv").write_text("t (s),\n")
    outside = tmp_path / "keep.txt"
    outside.write_text("mine")
    (out / "link").symlink_to(outside)
    assert prepare_out_dir(out, True) == out
    assert sorted(p.name for p in out.iterdir()) == [MARKER]
    assert outside.read_text() == "mine"                  # a link is removed, not followed


def test_overwrite_refuses_a_folder_forcer_did_not_write(tmp_path):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "chapter5.tex").write_text("x")
    message = _refused(out, overwrite=True)
    assert message.endswith(f"was not written by forcer (no {MARKER}); refusing to clear it; "
                            "choose another --out")
    with pytest.raises(OutputDirError):
        prepare_out_dir(out, True)
    assert (out / "chapter5.tex").exists()


@pytest.mark.parametrize("where, role", [("cwd", "the current directory"),
                                         ("home", "the home directory"),
                                         ("parent", "a parent of the current directory")])
def test_overwrite_refuses_the_current_and_home_directories(tmp_path, monkeypatch, where, role):
    home, work = tmp_path / "home", tmp_path / "home" / "work"
    work.mkdir(parents=True)
    for folder in (home, work):
        (folder / MARKER).write_text("")                  # marked, so only the place protects
    monkeypatch.chdir(work)
    monkeypatch.setenv("HOME", str(home))
    out = {"cwd": Path("."), "home": home, "parent": Path("..")}[where]
    if where == "parent":
        monkeypatch.setenv("HOME", str(tmp_path / "elsewhere"))
    assert f"is {role}; refusing to clear it" in _refused(out, overwrite=True)
    assert (work / MARKER).exists() and (home / MARKER).exists()


def test_overwrite_refuses_the_root_folder(monkeypatch):
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: True)   # as root, the one who could
    assert "is the root folder; refusing to clear it" in _refused(Path("/"), overwrite=True)
