"""The Python layer covers the real header: generated ABI up to date, every function wrapped."""

import ctypes
import os
import re

import aero
from aero import _abi, _header, _lib

from conftest import header_path

PKG = os.path.dirname(aero.__file__)


def test_generated_abi_matches_the_header():
    with open(os.path.join(PKG, "_abi.py"), encoding="utf-8") as f:
        committed = f.read()
    fresh = _header.generate(_header.parse_file(header_path()))
    assert committed == fresh, (
        "aero/_abi.py is stale: run `python bindings/python/aero/_header.py include/aero.h --write`"
    )


def test_every_header_function_has_a_python_binding():
    header = _header.parse_file(header_path())
    names = [f.name for f in header.functions]
    assert len(names) >= 15, names  # sanity: the parser found the declarations
    sources = ""
    for file in sorted(os.listdir(PKG)):
        if file.endswith(".py") and file not in ("_abi.py", "_header.py"):
            with open(os.path.join(PKG, file), encoding="utf-8") as f:
                sources += f.read()
    unbound = [n for n in names if not re.search(rf'"{n}"', sources)]
    assert not unbound, f"header functions without a Python wrapper: {unbound}"


def test_header_parser_sees_every_declaration():
    # Independent count: every "aero_xxx(" at the start of a declaration in the header.
    with open(header_path(), encoding="utf-8") as f:
        text = _header._strip_comments(f.read())
    declared = set(re.findall(r"\b(aero_\w+)\s*\(", text))
    parsed = {f.name for f in _header.parse_file(header_path()).functions}
    assert declared == parsed


def test_library_exports_every_header_function():
    lib = _lib.library()
    assert not lib.missing, f"{lib.path} lacks {sorted(lib.missing)}"


def test_runtime_version_matches_the_header():
    assert aero.version_number() == _abi.AERO_VERSION_NUMBER
    assert re.fullmatch(r"\d+\.\d+\.\d+", aero.version())


def test_a_library_of_another_version_is_refused(monkeypatch):
    # The real library, loaded by bindings that claim another header version.
    monkeypatch.setattr(_abi, "AERO_VERSION_NUMBER", _abi.AERO_VERSION_NUMBER + 1)
    try:
        _lib._Library(aero.library_path())
    except aero.UnsupportedError as e:
        assert "install the library and the bindings of one release" in str(e)
    else:
        raise AssertionError("a library of another version was accepted")


def test_struct_sizes_are_plausible():
    # Field types come from the header; an 8-byte seed forces 8-byte alignment.
    assert ctypes.sizeof(_abi.AeroTunnelDef) % 8 == 0
    assert ctypes.sizeof(_abi.AeroMetrics) == 8 * len(_abi.AeroMetrics._fields_)


def test_parser_reads_cbindgen_constructs():
    h = _header.parse(
        """
        #define AERO_X 3
        #define AERO_S "1.2.3"
        typedef uint32_t AeroThing;
        typedef struct AeroOpaque AeroOpaque;
        typedef struct AeroPair { float a; uint64_t b[2]; } AeroPair;
        typedef int32_t (*AeroCb)(uint64_t step, const AeroPair *p, void *user);
        AeroThing aero_f(const AeroOpaque *o, AeroPair *p,
                         AeroCb cb, void *user, const char *path);
        """
    )
    assert h.defines == {"AERO_X": "3", "AERO_S": '"1.2.3"'}
    assert h.opaque == ["AeroOpaque"]
    assert [p.name for p in h.structs["AeroPair"]] == ["a", "b"]
    assert h.structs["AeroPair"][1].array == 2
    assert [p.name for p in h.callbacks["AeroCb"].params] == ["step", "p", "user"]
    (fn,) = h.functions
    assert [p.ctype for p in fn.params] == [
        "const AeroOpaque*", "AeroPair*", "AeroCb", "void*", "const char*",
    ]
    src = _header.generate(h)
    ns = {}
    exec(src, ns)
    restype, argtypes, names = ns["FUNCTIONS"]["aero_f"]
    assert restype is ctypes.c_uint32
    assert argtypes[0] is ctypes.c_void_p and argtypes[4] is ctypes.c_char_p
    assert names == ("o", "p", "cb", "user", "path")
    assert ctypes.sizeof(ns["AeroPair"]) == 24
