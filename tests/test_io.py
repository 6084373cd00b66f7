"""The file edge of the library (:mod:`selaxis.io`): the one reader of text files and the design
writer, whose failures are errors naming the file, never an OSError or a UnicodeDecodeError."""

from __future__ import annotations

import pytest

import selaxis as sx
from selaxis.io import _read_text, element_to_toml, read_element, write_element

EL = sx.Element.default()


def test_no_element_is_named(tmp_path):
    for call in (lambda: element_to_toml(None), lambda: write_element(None, tmp_path / "e.toml")):
        with pytest.raises(sx.InputError, match="^element must be an Element, got NoneType$"):
            call()  # type: ignore[arg-type]


def test_a_design_written_where_no_file_can_be_is_an_element_file_error(tmp_path):
    with pytest.raises(sx.ElementFileError, match=r"^.+: cannot be written \(Is a directory\)$"):
        write_element(EL, tmp_path)  # a folder of that name
    (tmp_path / "plain").write_text("a file, not a folder")
    with pytest.raises(sx.ElementFileError, match="cannot be written"):
        write_element(EL, tmp_path / "plain" / "e.toml")
    with pytest.raises(sx.ElementFileError, match="^path must be a file name, got None$"):
        write_element(EL, None)  # type: ignore[arg-type]
    assert read_element(write_element(EL, tmp_path / "new" / "e.toml")) == EL


def test_the_text_reader_names_the_file_and_raises_the_callers_error(tmp_path):
    class Custom(sx.InputError):
        pass

    with pytest.raises(Custom, match="missing.csv: no such file$"):
        _read_text(tmp_path / "missing.csv", Custom)
    bad = tmp_path / "bad.csv"
    bad.write_bytes(b"t,f1\n0,\xff\n")
    with pytest.raises(Custom, match=r"bad.csv: not UTF-8 text \(byte 7\)"):
        _read_text(bad, Custom)
    with pytest.raises(Custom, match="cannot be read"):
        _read_text(tmp_path, Custom)
    with pytest.raises(Custom, match="^path must be a file name, got 5$"):
        _read_text(5, Custom)
    (tmp_path / "ok.csv").write_bytes(b"t,f1\r\n0,1\r\n")
    assert _read_text(tmp_path / "ok.csv", Custom)[1] == "t,f1\r\n0,1\r\n"  # line ends as written


def test_designs_and_force_profiles_use_that_reader(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'name = "\xff"\n')
    with pytest.raises(sx.ElementFileError, match="not UTF-8 text"):
        read_element(bad)
    with pytest.raises(sx.InputError, match="missing.csv: no such file$"):
        sx.read_profile(tmp_path / "missing.csv")
    (tmp_path / "p.csv").write_bytes(b"t,f1,f2\n0,\xff,0\n")
    with pytest.raises(sx.InputError, match="not UTF-8 text"):
        sx.read_profile(tmp_path / "p.csv")
