"""Reading YAML with positions: typed accessors over composed nodes, errors with file:line:col.

``yaml.compose`` keeps each node's start mark; every accessor here checks one value's
type and range and, when it is wrong, raises :class:`MissionError` naming the file, the
1-based line and column, the field path (``vehicles[2].route[0]``) and what would be
valid. Unknown and duplicate keys are errors; a key that differs from a known one only
by its unit suffix gets a hint naming the right key.

Hostile or mistaken input ends in one MissionError line, in bounded time and memory
(:func:`read_source`, :func:`compose_file`): only a regular file is opened (a directory,
FIFO or device is named as such; a FIFO is never opened, so nothing blocks), at most
``MAX_FILE_BYTES`` are read, the text must be UTF-8 (a BOM for UTF-16/32 or NUL bytes are
named), and before composing, one streaming pass over the parser's events refuses
nesting deeper than ``MAX_DEPTH`` (the composer recurses), more than ``MAX_ALIASES``
aliases (anchor/alias bombs) and more than ``MAX_NODES`` nodes.
"""

from __future__ import annotations

import difflib
import math
import os
import stat
from dataclasses import dataclass, field
from typing import Iterator

import yaml

_UNIT_SUFFIXES = ("_m_s2", "_m_s", "_deg_s", "_rad_s", "_kg_m2", "_1_s", "_deg", "_rad", "_ms", "_us",
                  "_s", "_mm", "_cm", "_km", "_m", "_ft", "_kg", "_g", "_n", "_nm", "_hz", "_kmh", "_mph")

_TAG = "tag:yaml.org,2002:"

MAX_FILE_BYTES = 1 << 20
"""Largest mission file read [bytes]: 1 MiB, ~200 times the largest shipped mission (5.4 kB)."""
MAX_DEPTH = 32
"""Deepest nesting of lists and mappings: the mission format needs 6."""
MAX_ALIASES = 1000
"""Most aliases (``*name``) in one file; an alias bomb needs many more to blow up."""
MAX_NODES = 20_000
"""Most scalars, lists and mappings in one file: the paper's mission has ~700; composing
20,000 in pure Python takes ~0.5 s."""
_FAST_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
"""libyaml's parser for the bounds pass when PyYAML has it (100 times faster on a 1 MiB file)."""


@dataclass(frozen=True)
class Issue:
    """One problem in a mission file, printable as ``file:line:col: field: message; expected ...``."""

    file: str
    line: int
    column: int
    field: str
    message: str
    expected: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}: {self.field}: {self.message}; expected {self.expected}"


class MissionError(Exception):
    """A mission file is invalid; ``issues`` lists every problem found (at least one)."""

    def __init__(self, issues: list[Issue] | tuple[Issue, ...]) -> None:
        if not issues:
            raise ValueError("MissionError needs at least one issue")
        self.issues = tuple(issues)
        super().__init__("\n".join(str(i) for i in self.issues))

    @property
    def first(self) -> Issue:
        return self.issues[0]

    @property
    def file(self) -> str:
        return self.first.file

    @property
    def line(self) -> int:
        return self.first.line

    @property
    def column(self) -> int:
        return self.first.column

    @property
    def field(self) -> str:
        """Field path of the first issue, e.g. ``vehicles[2].route[0]``."""
        return self.first.field


@dataclass(frozen=True)
class SourceMap:
    """Where each field of a loaded mission was written: path -> (line, column), 1-based."""

    file: str
    marks: dict[str, tuple[int, int]] = field(default_factory=dict, hash=False, compare=False)

    def where(self, path: str) -> tuple[int, int]:
        """Position of ``path``, else of its nearest recorded parent, else (1, 1)."""
        p = path
        while p:
            if p in self.marks:
                return self.marks[p]
            cut = max(p.rfind("."), p.rfind("["))
            p = p[:cut] if cut > 0 else ""
        return (1, 1)

    def issue(self, path: str, message: str, expected: str) -> Issue:
        line, col = self.where(path)
        return Issue(self.file, line, col, path, message, expected)


def _stem(key: str) -> str:
    for suf in _UNIT_SUFFIXES:
        if key.endswith(suf) and len(key) > len(suf):
            return key[: -len(suf)]
    return key


_CONSTRUCTOR = yaml.SafeLoader("")


class Node:
    """A YAML node with its field path, for typed, positioned reading."""

    def __init__(self, node: yaml.Node, path: str, smap: SourceMap) -> None:
        self.node = node
        self.path = path
        self.smap = smap
        smap.marks.setdefault(path, self.mark)

    @property
    def mark(self) -> tuple[int, int]:
        m = self.node.start_mark
        return (m.line + 1, m.column + 1)

    def error(self, message: str, expected: str) -> MissionError:
        line, col = self.mark
        return MissionError([Issue(self.smap.file, line, col, self.path or "<document>", message, expected)])

    def _describe(self) -> str:
        n = self.node
        if isinstance(n, yaml.MappingNode):
            return "a mapping"
        if isinstance(n, yaml.SequenceNode):
            return "a list"
        tag = n.tag[len(_TAG):] if n.tag.startswith(_TAG) else n.tag
        kind = {"str": "string", "int": "integer", "float": "number", "bool": "boolean",
                "null": "null (empty)"}.get(tag, tag)
        value = " ".join(str(n.value).split())
        return f"{kind} '{value[:40]}…'" if len(value) > 40 else f"{kind} '{value}'"

    def _scalar(self, tag: str) -> bool:
        return isinstance(self.node, yaml.ScalarNode) and self.node.tag == _TAG + tag

    # -- scalars ----------------------------------------------------------------------
    def is_null(self) -> bool:
        return self._scalar("null")

    def as_float(self, unit: str, *, min_value: float | None = None, max_value: float | None = None,
                 min_inclusive: bool = True, max_inclusive: bool = True, example: str | None = None) -> float:
        """A finite number; ``unit`` says in words what the key's unit is (for messages)."""
        ok_range = _range_text(min_value, max_value, min_inclusive, max_inclusive)
        expected = f"a number{ok_range} in {unit}" + (f" (e.g. {example})" if example else "")
        if not (self._scalar("int") or self._scalar("float")):
            hint = ""
            if self._scalar("str") and any(c.isalpha() for c in self.node.value) and any(
                    c.isdigit() for c in self.node.value):
                hint = " (units go in the key name, not in the value)"
            raise self.error(f"wrong type: got {self._describe()}{hint}", expected)
        value = float(_CONSTRUCTOR.construct_object(self.node))
        if not math.isfinite(value):
            raise self.error(f"value {self.node.value} is not finite", expected)
        if min_value is not None and (value < min_value or (not min_inclusive and value == min_value)):
            raise self.error(f"value {value:g} out of range", expected)
        if max_value is not None and (value > max_value or (not max_inclusive and value == max_value)):
            raise self.error(f"value {value:g} out of range", expected)
        return value

    def as_int(self, what: str, *, min_value: int | None = None, max_value: int | None = None) -> int:
        expected = f"an integer{_range_text(min_value, max_value, True)} ({what})"
        if not self._scalar("int"):
            raise self.error(f"wrong type: got {self._describe()}", expected)
        value = int(_CONSTRUCTOR.construct_object(self.node))
        if (min_value is not None and value < min_value) or (max_value is not None and value > max_value):
            raise self.error(f"value {value} out of range", expected)
        return value

    def as_str(self, what: str, choices: tuple[str, ...] | None = None) -> str:
        expected = f"one of {', '.join(choices)}" if choices else f"a string ({what})"
        if not self._scalar("str"):
            raise self.error(f"wrong type: got {self._describe()}", expected)
        value = str(self.node.value)
        if choices is not None and value not in choices:
            raise self.error(f"unknown value '{value}'", expected)
        return value

    def as_bool(self, what: str) -> bool:
        if not self._scalar("bool"):
            raise self.error(f"wrong type: got {self._describe()}", f"true or false ({what})")
        return bool(_CONSTRUCTOR.construct_object(self.node))

    # -- collections ------------------------------------------------------------------
    def as_list(self, what: str, *, min_len: int = 0, max_len: int | None = None) -> list["Node"]:
        size = f"at least {min_len} " if min_len else ""
        expected = f"a list of {size}{what}"
        if not isinstance(self.node, yaml.SequenceNode):
            raise self.error(f"wrong type: got {self._describe()}", expected)
        items = [Node(n, f"{self.path}[{i}]", self.smap) for i, n in enumerate(self.node.value)]
        if len(items) < min_len or (max_len is not None and len(items) > max_len):
            n = f"exactly {min_len}" if max_len == min_len else f"{min_len}..{max_len}" if max_len else f">= {min_len}"
            raise self.error(f"list has {len(items)} entries", f"{n} entries ({what})")
        return items

    def as_vector(self, n: int, unit: str) -> tuple[float, ...]:
        """A list of exactly ``n`` finite numbers."""
        items = self.as_list(f"{n} numbers in {unit}", min_len=n, max_len=n)
        return tuple(i.as_float(unit) for i in items)

    def as_named(self, what: str, *, min_len: int = 1) -> dict[str, "Node"]:
        """A mapping of free names (e.g. airframe names) -> nodes, names unique, at least ``min_len``."""
        expected = f"a mapping of name -> {what}"
        if not isinstance(self.node, yaml.MappingNode):
            raise self.error(f"wrong type: got {self._describe()}", expected)
        names = {str(k.value): "" for k, _ in self.node.value if isinstance(k, yaml.ScalarNode)}
        mapping = Mapping(self, names, ())
        if len(names) < min_len:
            raise self.error("no entries", f"{expected} (at least {min_len})")
        return {k: mapping[k] for k in mapping.keys()}

    def as_mapping(self, allowed: dict[str, str], required: tuple[str, ...] = ()) -> "Mapping":
        """A mapping whose keys are all in ``allowed`` (key -> description), with ``required`` present."""
        if not isinstance(self.node, yaml.MappingNode):
            raise self.error(f"wrong type: got {self._describe()}", f"a mapping with keys {', '.join(allowed)}")
        return Mapping(self, allowed, required)


class Mapping:
    """Checked access to a YAML mapping's values."""

    def __init__(self, owner: Node, allowed: dict[str, str], required: tuple[str, ...]) -> None:
        self.owner = owner
        self._values: dict[str, Node] = {}
        for key_node, value_node in owner.node.value:
            key = Node(key_node, owner.path, owner.smap)
            if not isinstance(key_node, yaml.ScalarNode):
                raise key.error("a key must be a plain name", f"one of {', '.join(allowed)}")
            name = str(key_node.value)
            path = f"{owner.path}.{name}" if owner.path else name
            if name in self._values:
                line = self._values[name].mark[0]
                raise Node(key_node, path, owner.smap).error(
                    f"duplicate key (first given on line {line})", "each key once")
            if name not in allowed:
                raise Node(key_node, path, owner.smap).error(*_unknown_key(name, allowed))
            self._values[name] = Node(value_node, path, owner.smap)
        for name in required:
            if name not in self._values:
                raise owner.error(f"missing field '{name}'", f"'{name}': {allowed[name]}")

    def __contains__(self, key: str) -> bool:
        return key in self._values

    def get(self, key: str) -> Node | None:
        return self._values.get(key)

    def __getitem__(self, key: str) -> Node:
        return self._values[key]

    def keys(self) -> Iterator[str]:
        return iter(self._values)

    def exactly_one(self, keys: tuple[str, ...], what: str) -> tuple[str, Node]:
        """The one of ``keys`` that is present (e.g. one position form)."""
        present = [k for k in keys if k in self._values]
        if len(present) != 1:
            msg = f"{' and '.join(present)} both given" if len(present) > 1 else f"no {what} given"
            raise self.owner.error(msg, f"exactly one of {', '.join(keys)}")
        return present[0], self._values[present[0]]


def _unknown_key(name: str, allowed: dict[str, str]) -> tuple[str, str]:
    stem = _stem(name)
    same_stem = [k for k in allowed if _stem(k) == stem and k != name]
    if same_stem:
        right = same_stem[0]
        return (f"wrong unit in key '{name}'; this field is '{right}'",
                f"'{right}': {allowed[right]}")
    close = difflib.get_close_matches(name, list(allowed), n=1, cutoff=0.75)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return f"unknown key '{name}'{hint}", f"one of {', '.join(allowed)}"


def _range_text(lo: float | None, hi: float | None, lo_inclusive: bool, hi_inclusive: bool = True) -> str:
    if lo is not None and hi is not None:
        return f" in {'[' if lo_inclusive else '('}{lo:g}, {hi:g}{']' if hi_inclusive else ')'}"
    if lo is not None:
        return f" >= {lo:g}" if lo_inclusive else f" > {lo:g}"
    if hi is not None:
        return f" <= {hi:g}" if hi_inclusive else f" < {hi:g}"
    return ""


def _file_issue(path: str, message: str, expected: str = "a mission YAML file (UTF-8 text)") -> MissionError:
    return MissionError([Issue(path, 1, 1, "<file>", message, expected)])


def read_source(path: str) -> str:
    """The text of the mission file ``path``, or MissionError saying in one line why not."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise _file_issue(path, "no such file", "the path of a mission YAML file") from None
    except OSError as exc:
        raise _file_issue(path, f"cannot read: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        kind = ("a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode)
                else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
                else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise _file_issue(path, f"is {kind}, not a file")
    if st.st_size > MAX_FILE_BYTES:
        raise _file_issue(path, f"file is {st.st_size} bytes, more than {MAX_FILE_BYTES} (1 MiB)",
                          "a mission YAML file of at most 1 MiB")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise _file_issue(path, f"cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:  # grew since the stat
        raise _file_issue(path, f"file is more than {MAX_FILE_BYTES} bytes (1 MiB)", "a mission YAML file of at most 1 MiB")
    if data.startswith((b"\xff\xfe", b"\xfe\xff", b"\x00\x00\xfe\xff")):
        raise _file_issue(path, "text is UTF-16 or UTF-32 (a byte-order mark at the start)", "UTF-8 text")
    nul = data.find(b"\x00")
    if nul >= 0:
        raise _file_issue(path, f"binary data (a NUL byte at offset {nul}), not a text file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _file_issue(path, f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})",
                          "UTF-8 text") from None


def _check_shape(path: str, text: str) -> None:
    """One streaming pass over the parser's events: depth, aliases and nodes bounded."""
    depth = aliases = nodes = 0
    for ev in yaml.parse(text, Loader=_FAST_LOADER):
        if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            nodes += 1
            if depth > MAX_DEPTH:
                m = ev.start_mark
                raise MissionError([Issue(path, m.line + 1, m.column + 1, "<document>",
                                          f"nesting deeper than {MAX_DEPTH} levels", "a mission mapping (6 levels deep)")])
        elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
        elif isinstance(ev, yaml.ScalarEvent):
            nodes += 1
        elif isinstance(ev, yaml.AliasEvent):
            aliases += 1
            if aliases > MAX_ALIASES:
                m = ev.start_mark
                raise MissionError([Issue(path, m.line + 1, m.column + 1, "<document>",
                                          f"more than {MAX_ALIASES} aliases", "a mission without an alias bomb")])
        if nodes > MAX_NODES:
            m = ev.start_mark
            raise MissionError([Issue(path, m.line + 1, m.column + 1, "<document>", f"more than {MAX_NODES} values",
                                      "a mission of a few thousand values")])


def compose_file(path: str, text: str) -> tuple[Node, SourceMap]:
    """Parse ``text`` (the contents of ``path``) into a positioned root node."""
    smap = SourceMap(path)
    try:
        _check_shape(path, text)
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        problem = " ".join(str(exc.problem or exc.context or "cannot parse").split())
        raise MissionError([Issue(path, line, col, "<document>", f"YAML syntax error: {problem}",
                                  "valid YAML (indent with spaces, 'key: value', lists with '- ')")]) from None
    except yaml.YAMLError as exc:
        text1 = " ".join(str(getattr(exc, "reason", None) or exc).split())
        raise MissionError([Issue(path, 1, 1, "<document>", f"YAML error: {text1}", "valid YAML")]) from None
    except (RecursionError, MemoryError):
        raise MissionError([Issue(path, 1, 1, "<document>", "too deeply nested or too large to read",
                                  "a mission mapping")]) from None

    if root is None:
        raise MissionError([Issue(path, 1, 1, "<document>", "the file is empty",
                                  "a mission mapping (see the mission format in the README)")])
    return Node(root, "", smap), smap
