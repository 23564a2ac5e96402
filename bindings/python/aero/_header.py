"""Reader of the C header `include/aero.h` and generator of the raw ctypes layer `_abi.py`.

The header is the single source of truth of the C ABI. This module parses the subset of C that
cbindgen emits (``#define`` constants, scalar typedefs, opaque and field structs, function
pointer typedefs, function declarations) and writes `_abi.py`: constants, `ctypes.Structure`
classes and a table of function prototypes. A test regenerates it from the header and fails on
any difference, so the Python layer cannot fall behind the library.

Run ``python bindings/python/aero/_header.py include/aero.h --write`` to regenerate,
``--check`` to verify.
"""

from __future__ import annotations

import ast
import dataclasses
import os
import re
import sys

#: C scalar types and their ctypes names.
SCALARS = {
    "void": None,
    "bool": "ctypes.c_bool",
    "_Bool": "ctypes.c_bool",
    "char": "ctypes.c_char",
    "int": "ctypes.c_int",
    "unsigned int": "ctypes.c_uint",
    "float": "ctypes.c_float",
    "double": "ctypes.c_double",
    "int8_t": "ctypes.c_int8",
    "int16_t": "ctypes.c_int16",
    "int32_t": "ctypes.c_int32",
    "int64_t": "ctypes.c_int64",
    "uint8_t": "ctypes.c_uint8",
    "uint16_t": "ctypes.c_uint16",
    "uint32_t": "ctypes.c_uint32",
    "uint64_t": "ctypes.c_uint64",
    "size_t": "ctypes.c_size_t",
    "uintptr_t": "ctypes.c_size_t",
    "intptr_t": "ctypes.c_ssize_t",
}


@dataclasses.dataclass
class Param:
    """One function parameter or struct field: C type text and name."""

    ctype: str
    name: str
    #: Array length: a number, or the name of the constant that holds it.
    array: int | str | None = None


@dataclasses.dataclass
class Function:
    """A function declaration: return type, name, parameters."""

    restype: str
    name: str
    params: list[Param]


@dataclasses.dataclass
class Header:
    """Everything the generator needs from the header."""

    defines: dict[str, str]
    typedefs: dict[str, str]
    opaque: list[str]
    structs: dict[str, list[Param]]
    callbacks: dict[str, Function]
    functions: list[Function]


def _strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    return re.sub(r"//[^\n]*", " ", text)


def _split_decl(decl: str) -> Param:
    """`const float *heights` → Param('const float *', 'heights'); handles `x[3]`."""
    decl = " ".join(decl.replace("*", " * ").split())
    array: str | None = None
    m = re.match(r"^(.*\S)\s*\[\s*(\w+)\s*\]$", decl)
    if m:
        decl, array = m.group(1), m.group(2)
    m = re.match(r"^(.*?)\s*(\w+)$", decl)
    if not m or not m.group(1):
        return Param(decl, "")
    ctype = m.group(1).replace(" *", "*").strip()
    return Param(ctype, m.group(2), int(array) if array and array.isdigit() else array)


def _params(text: str) -> list[Param]:
    text = text.strip()
    if text in ("", "void"):
        return []
    return [_split_decl(p) for p in text.split(",")]


def parse(text: str) -> Header:
    """Parses cbindgen output. Unknown constructs raise ValueError naming them."""
    defines: dict[str, str] = {}
    for define in re.finditer(r"^\s*#\s*define\s+(AERO_\w+)[ \t]+(.+?)\s*$", text, flags=re.M):
        defines[define.group(1)] = _strip_comments(define.group(2)).strip()
    body = _strip_comments(text)
    body = re.sub(r"^\s*#[^\n]*$", " ", body, flags=re.M)  # other preprocessor lines
    body = re.sub(r'extern\s+"C"\s*\{', " ", body)
    typedefs: dict[str, str] = {}
    opaque: list[str] = []
    structs: dict[str, list[Param]] = {}
    callbacks: dict[str, Function] = {}
    functions: list[Function] = []
    statements = []
    # Statements end at ';' outside braces.
    depth = 0
    start = 0
    for k, ch in enumerate(body):
        if ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
        elif ch == ";" and depth == 0:
            statements.append(body[start:k])
            start = k + 1
    for raw in statements:
        stmt = " ".join(raw.split())
        stmt = stmt.lstrip("}").strip()
        if not stmt:
            continue
        typedef = re.match(r"^typedef (?:struct|enum) (\w+)? ?\{(.*)\} (\w+)$", stmt)
        if typedef:
            name = typedef.group(3)
            fields = [_split_decl(f) for f in typedef.group(2).split(";") if f.strip()]
            structs[name] = fields
            continue
        plain = re.match(r"^(?:typedef )?struct (\w+) \{(.*)\}$", stmt)
        if plain:
            structs[plain.group(1)] = [
                _split_decl(f) for f in plain.group(2).split(";") if f.strip()
            ]
            continue
        m = re.match(r"^typedef struct (\w+) (\w+)$", stmt)
        if m:
            if m.group(2) not in structs and m.group(2) not in opaque:
                opaque.append(m.group(2))
            continue
        m = re.match(r"^typedef (.+?) ?\( ?\* ?(\w+) ?\) ?\((.*)\)$", stmt)
        if m:
            callbacks[m.group(2)] = Function(m.group(1).strip(), m.group(2), _params(m.group(3)))
            continue
        m = re.match(r"^typedef ([\w ]+?) (\w+)$", stmt)
        if m:
            typedefs[m.group(2)] = m.group(1)
            continue
        m = re.match(r"^struct (\w+)$", stmt)
        if m:
            opaque.append(m.group(1))
            continue
        m = re.match(r"^(?:extern )?([\w \*]+?) ?\*? ?(aero_\w+) ?\((.*)\)$", stmt)
        if m:
            head = stmt[: stmt.index(m.group(2))].strip()
            head = head.removeprefix("extern ").strip()
            restype = head.replace(" *", "*").strip()
            functions.append(Function(restype, m.group(2), _params(m.group(3))))
            continue
        raise ValueError(f"aero.h: cannot read statement: {stmt[:120]}")
    opaque = [o for o in opaque if o not in structs]
    return Header(defines, typedefs, opaque, structs, callbacks, functions)


def parse_file(path: str) -> Header:
    """Reads and parses a header file."""
    with open(path, encoding="utf-8") as f:
        return parse(f.read())


class _Types:
    """Maps C type text to ctypes expressions for one header."""

    def __init__(self, header: Header):
        self.h = header

    def base(self, name: str) -> str:
        name = name.replace("const ", "").replace("struct ", "").strip()
        if name in SCALARS:
            return SCALARS[name] or "None"
        if name in self.h.typedefs:
            return self.base(self.h.typedefs[name])
        if name in self.h.structs:
            return name
        if name in self.h.callbacks:
            return name
        if name in self.h.opaque:
            return "OPAQUE"
        raise ValueError(f"aero.h: unknown type {name!r}")

    def expr(self, ctype: str) -> str:
        stars = ctype.count("*")
        base_name = ctype.replace("*", "").strip()
        b = self.base(base_name)
        if stars == 0:
            if b == "OPAQUE":
                raise ValueError(f"aero.h: opaque type {ctype!r} used by value")
            return b
        plain = base_name.replace("const ", "").strip()
        if stars == 1 and plain == "char":
            return "ctypes.c_char_p"
        if stars == 1 and (b == "OPAQUE" or b == "None"):
            return "ctypes.c_void_p"
        if stars == 2 and b == "OPAQUE":
            return "ctypes.POINTER(ctypes.c_void_p)"
        inner = "ctypes.c_void_p" if b in ("OPAQUE", "None") else b
        for _ in range(stars - (1 if b in ("OPAQUE", "None") else 0)):
            inner = f"ctypes.POINTER({inner})"
        return inner


def _literal(value: str, known: set[str]) -> str:
    """A #define's value as Python source: a number, a string, or an integer expression of
    earlier constants (e.g. the version number built from its parts)."""
    value = value.strip()
    m = re.match(r"^\((?:u?int\d+_t|float|double|size_t)\)\s*(.+)$", value)
    if m:
        value = m.group(1).strip()
    if re.match(r'^".*"$', value):
        return value
    if re.match(r"^-?\d+\.\d*([eE][-+]?\d+)?[fF]?$", value):
        return value.rstrip("fF")
    expr = re.sub(r"\b(0x[0-9a-fA-F]+|\d+)[uUlL]+\b", r"\1", value)
    try:
        tree = ast.parse(expr, mode="eval")
    except SyntaxError:
        tree = None
    allowed = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Constant, ast.Name, ast.Load,
               ast.operator, ast.unaryop)
    if tree is not None and all(isinstance(n, allowed) for n in ast.walk(tree)):
        names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
        consts = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)]
        if names <= known and all(isinstance(c, int) for c in consts):
            return expr
    raise ValueError(f"aero.h: cannot read the value of a #define: {value!r}")


def generate(header: Header) -> str:
    """Source of `_abi.py` for a parsed header (deterministic)."""
    t = _Types(header)
    out = [
        '"""Raw ctypes description of the C ABI, generated from include/aero.h.',
        "",
        "Generated by `python bindings/python/aero/_header.py include/aero.h --write`; do not edit.",
        '"""',
        "",
        "import ctypes",
        "",
        "# Constants (#define AERO_*).",
    ]
    known: set[str] = set()
    for name, value in header.defines.items():
        if name.endswith("_H") or not value:
            continue
        out.append(f"{name} = {_literal(value, known)}")
        known.add(name)
    out.append("")
    out.append("#: Opaque handle types (pointers to them are `ctypes.c_void_p`).")
    out.append(f"OPAQUE_TYPES = {tuple(header.opaque)!r}")
    out.append("")
    # Structs in dependency order (the header already declares them in order).
    for name, fields in header.structs.items():
        out.append("")
        out.append(f"class {name}(ctypes.Structure):")
        out.append(f'    """`{name}` of aero.h."""')
        out.append("")
        out.append("    _fields_ = [")
        for f in fields:
            e = t.expr(f.ctype)
            if f.array is not None:
                e = f"{e} * {f.array}"
            out.append(f'        ("{f.name}", {e}),')
        out.append("    ]")
        out.append("")
    for name, cb in header.callbacks.items():
        args = ", ".join([t.expr(cb.restype)] + [t.expr(p.ctype) for p in cb.params])
        out.append(f"{name} = ctypes.CFUNCTYPE({args})")
        names = ", ".join(repr(p.name) for p in cb.params)
        out.append(f"{name}_PARAMS = ({names}{',' if len(cb.params) == 1 else ''})")
        out.append("")
    out.append("")
    out.append("#: name → (restype, argtypes, parameter names), in header order.")
    out.append("FUNCTIONS = {")
    for fn in header.functions:
        args = ", ".join(t.expr(p.ctype) for p in fn.params)
        if len(fn.params) == 1:
            args += ","
        names = ", ".join(repr(p.name) for p in fn.params)
        if len(fn.params) == 1:
            names += ","
        out.append(f'    "{fn.name}": ({t.expr(fn.restype)}, ({args}), ({names})),')
    out.append("}")
    out.append("")
    return "\n".join(out)


def _main(argv: list[str]) -> int:
    if len(argv) < 1 or argv[0].startswith("-"):
        print("usage: _header.py include/aero.h [--write|--check]", file=sys.stderr)
        return 2
    src = generate(parse_file(argv[0]))
    target = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_abi.py")
    if "--write" in argv:
        with open(target, "w", encoding="utf-8") as f:
            f.write(src)
        return 0
    if "--check" in argv:
        with open(target, encoding="utf-8") as f:
            if f.read() != src:
                print(f"{target} is stale; regenerate with --write", file=sys.stderr)
                return 1
        return 0
    sys.stdout.write(src)
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
