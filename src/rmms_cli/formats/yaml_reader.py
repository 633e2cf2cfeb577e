"""Reading one YAML document safely: no tags, no duplicate keys, bounded size, nodes and nesting.

This is the one YAML entry point of rmms: catalogs, assemblies and every other
YAML file kind (the design-search file) are read with :func:`load_yaml` or
:func:`load_yaml_document`. Every problem raises
:class:`rmms_cli.errors.RmmsInputError` naming the file and, where there is
one, the line and column, in plain words (the common indentation mistakes are
translated). What the document means is checked by the caller
(:mod:`rmms_cli.formats.yaml_schema` for catalogs and assemblies).

How the bounds hold
    The file size is checked before reading. Nodes are counted *while the
    document is composed* (an alias counts the size of what it repeats, at
    every use), and composing stops at :data:`MAX_YAML_NODES`, so a runaway or
    alias-bomb file costs time and memory proportional to the limit, not to
    what it would expand to. The events come from libyaml when PyYAML has it
    (about 25 times faster than the pure-Python scanner), else from PyYAML's
    own parser; composing, the node count and construction are ours in both
    cases, and syntax errors of both parsers are translated to the same words.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import yaml
import yaml.constructor
import yaml.resolver
from yaml.events import (
    AliasEvent,
    MappingEndEvent,
    MappingStartEvent,
    ScalarEvent,
    SequenceEndEvent,
    SequenceStartEvent,
    StreamEndEvent,
)
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from rmms_cli.errors import RmmsInputError, quote
from rmms_cli.limits import MAX_DOCUMENT_NODES, MAX_FILE_BYTES, MAX_NESTING_DEPTH, read_input_file

__all__ = ["MAX_FILE_BYTES", "MAX_YAML_NODES", "MAX_NESTING_DEPTH", "YamlDocument", "load_yaml", "load_yaml_document", "parse_yaml_text"]

#: Largest number of YAML nodes (aliases counted every time they are used); see :mod:`rmms_cli.limits`.
MAX_YAML_NODES = MAX_DOCUMENT_NODES

_MERGE_TAG = "tag:yaml.org,2002:merge"
#: Characters YAML does not allow in a stream (PyYAML's Reader.NON_PRINTABLE).
_NON_PRINTABLE = re.compile("[^\x09\x0a\x0d\x20-\x7e\x85\xa0-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


class _Positioned:
    """A node that is its own (small) mark: ``start_mark`` and ``end_mark`` are the node, with ``line`` and ``column``.

    A composed document holds one node per value; keeping the position packed
    in one integer slot, and no ``__dict__``, makes a node about 90 bytes
    instead of about 400 with PyYAML's nodes and marks.
    """

    __slots__ = ()
    _pos: int  # (line << 24) | column, a slot of each node class

    if TYPE_CHECKING:  # Node's attributes, as the type checker sees them (here: read-only, the node itself)
        start_mark: Any
        end_mark: Any
    else:

        @property
        def start_mark(self) -> _Positioned:
            return self

        end_mark = start_mark

    @property
    def line(self) -> int:
        return self._pos >> 24

    @property
    def column(self) -> int:
        return self._pos & 0xFFFFFF


def _pack(mark: Any) -> int:
    return (mark.line << 24) | min(mark.column, 0xFFFFFF)


class _ScalarNode(_Positioned, ScalarNode):
    __slots__ = ("tag", "value", "style", "_pos")

    def __init__(self, tag: str, value: str, pos: int, style: str | None):
        self.tag, self.value, self.style, self._pos = tag, value, style, pos


class _SequenceNode(_Positioned, SequenceNode):
    __slots__ = ("tag", "value", "flow_style", "_pos")

    def __init__(self, tag: str, value: list, pos: int, flow_style: bool | None):
        self.tag, self.value, self.flow_style, self._pos = tag, value, flow_style, pos


class _MappingNode(_Positioned, MappingNode):
    __slots__ = ("tag", "value", "flow_style", "_pos")

    def __init__(self, tag: str, value: list, pos: int, flow_style: bool | None):
        self.tag, self.value, self.flow_style, self._pos = tag, value, flow_style, pos


class _Composer:
    """Composes the node graph from parser events, counting nodes as it goes.

    A replacement for :class:`yaml.composer.Composer` (same node graph) that
    stops at ``node_limit`` expanded nodes and ``MAX_NESTING_DEPTH`` levels,
    refuses an alias to a node that contains it, and keeps small marks.
    """

    node_limit = MAX_YAML_NODES

    if TYPE_CHECKING:  # given by the parser and the resolver that a loader mixes in
        def get_event(self) -> Any: ...
        def peek_event(self) -> Any: ...
        def check_event(self, *choices: Any) -> bool: ...
        def descend_resolver(self, current_node: Any, current_index: Any) -> None: ...
        def ascend_resolver(self) -> None: ...
        def resolve(self, kind: Any, value: Any, implicit: Any) -> Any: ...

    def _compose_init(self) -> None:
        self.anchors: dict[str, Node] = {}
        self._anchor_size: dict[str, int] = {}
        self._count = 0
        self._depth = 0

    def get_single_node(self) -> Node | None:
        self._compose_init()
        self.get_event()  # stream start
        document = None
        if not self.check_event(StreamEndEvent):
            self.get_event()  # document start
            document = self._compose(None, None)
            self.get_event()  # document end
        if not self.check_event(StreamEndEvent):
            event = self.get_event()
            raise yaml.composer.ComposerError(None, None, "several documents in one file ('---'); expected one", event.start_mark)
        self.get_event()
        self.anchors = {}
        return document

    def _tick(self, n: int, mark: Any) -> None:
        self._count += n
        if self._count > self.node_limit:
            raise RmmsInputError(
                f"line {mark.line + 1}: the YAML document expands to more than {self.node_limit} nodes "
                "(an alias bomb or a runaway file?)"
            )

    def _compose(self, parent: Node | None, index: Any) -> Node:
        if self.check_event(AliasEvent):
            event = self.get_event()
            anchor = event.anchor
            if anchor not in self.anchors:
                raise yaml.composer.ComposerError(None, None, f"found undefined alias {quote(anchor)}", event.start_mark)
            if anchor not in self._anchor_size:
                raise RmmsInputError(f"line {event.start_mark.line + 1}: recursive alias (a node that contains itself)")
            self._tick(self._anchor_size[anchor], event.start_mark)
            return self.anchors[anchor]
        event = self.peek_event()
        anchor = event.anchor
        if anchor is not None and anchor in self.anchors:
            raise yaml.composer.ComposerError(None, None, f"found duplicate anchor {quote(anchor)}", event.start_mark)
        before = self._count
        self._tick(1, event.start_mark)
        self._depth += 1
        if self._depth > MAX_NESTING_DEPTH:
            raise RmmsInputError(f"line {event.start_mark.line + 1}: the YAML document is nested more than {MAX_NESTING_DEPTH} levels deep")
        self.descend_resolver(parent, index)
        pos = _pack(event.start_mark)
        if self.check_event(ScalarEvent):
            event = self.get_event()
            tag = event.tag
            if tag is None or tag == "!":
                tag = self.resolve(ScalarNode, event.value, event.implicit)
            node: Node = _ScalarNode(tag, event.value, pos, event.style)
            if anchor is not None:
                self.anchors[anchor] = node
        elif self.check_event(SequenceStartEvent):
            event = self.get_event()
            tag = event.tag
            if tag is None or tag == "!":
                tag = self.resolve(SequenceNode, None, event.implicit)
            node = _SequenceNode(tag, [], pos, event.flow_style)
            if anchor is not None:
                self.anchors[anchor] = node
            k = 0
            while not self.check_event(SequenceEndEvent):
                node.value.append(self._compose(node, k))
                k += 1
            self.get_event()
        else:
            event = self.get_event()
            if not isinstance(event, MappingStartEvent):  # pragma: no cover - the parser guarantees it
                raise yaml.composer.ComposerError(None, None, "expected a node", event.start_mark)
            tag = event.tag
            if tag is None or tag == "!":
                tag = self.resolve(MappingNode, None, event.implicit)
            node = _MappingNode(tag, [], pos, event.flow_style)
            if anchor is not None:
                self.anchors[anchor] = node
            while not self.check_event(MappingEndEvent):
                key = self._compose(node, None)
                value = self._compose(node, key)
                node.value.append((key, value))
            self.get_event()
        self.ascend_resolver()
        self._depth -= 1
        if anchor is not None:
            self._anchor_size[anchor] = self._count - before
        return node


class _Constructor(yaml.constructor.SafeConstructor):
    """SafeConstructor that rejects duplicate mapping keys and reads ``1e-3`` as a number.

    PyYAML follows YAML 1.1, where ``1e-3`` and ``1.0e3`` (no decimal point, or no
    sign in the exponent) are strings; hand-written files use them as numbers, as
    YAML 1.2 does, so they are resolved as floats here.

    A merge key (``<<: *defaults``) is legal YAML: the mapping's own keys win over
    the merged ones, silently; only a key written twice in the mapping itself is a
    duplicate.
    """

    _merged: dict[int, int]  # id of a flattened mapping -> how many of its pairs were merged in (made on first use)

    def flatten_mapping(self, node: MappingNode) -> None:
        merged = getattr(self, "_merged", None)
        if merged is None:
            merged = self._merged = {}
        own = sum(1 for key, _ in node.value if key.tag != _MERGE_TAG)
        super().flatten_mapping(node)
        # After flattening, node.value is [merged pairs..., own pairs...]; remember where the own ones start.
        merged.setdefault(id(node), len(node.value) - own)


def _construct_mapping(loader: _Constructor, node: MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    n_merged = loader._merged.get(id(node), 0)
    out: dict = {}
    own: set = set()
    for k, (key_node, value_node) in enumerate(node.value):
        key = loader.construct_object(key_node, deep=deep)
        try:
            hash(key)
        except TypeError:
            raise RmmsInputError(f"line {key_node.start_mark.line + 1}: a mapping key must be a plain value") from None
        if k >= n_merged:
            if key in own:
                raise RmmsInputError(f"line {key_node.start_mark.line + 1}: duplicate key {quote(key)}")
            own.add(key)
        out[key] = loader.construct_object(value_node, deep=deep)
    return out


_Constructor.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)  # type: ignore[type-var]  # types-PyYAML: stock loaders only

#: Longest integer read (digits): far above every bound, and below Python's 4300-digit conversion limit (whose error would be shown).
_MAX_INT_DIGITS = 4000


def _construct_int(loader: _Constructor, node: ScalarNode) -> int:
    digits = sum(c.isdigit() for c in str(node.value))
    if digits > _MAX_INT_DIGITS:
        raise RmmsInputError(f"line {node.start_mark.line + 1}: an integer of {digits} digits is larger than any bound of rmms")
    return yaml.constructor.SafeConstructor.construct_yaml_int(loader, node)


_Constructor.add_constructor("tag:yaml.org,2002:int", _construct_int)  # type: ignore[type-var]  # types-PyYAML: stock loaders only


class _Resolver(yaml.resolver.Resolver):
    pass


_Resolver.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^(?:[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+|[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?)$"),
    list("-+0123456789."),
)


class _PyLoader(_Composer, yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser, _Constructor, _Resolver):
    """Pure-Python events (PyYAML's scanner and parser)."""

    def __init__(self, text: str):
        yaml.reader.Reader.__init__(self, text)
        yaml.scanner.Scanner.__init__(self)
        yaml.parser.Parser.__init__(self)
        _Constructor.__init__(self)
        _Resolver.__init__(self)


_LOADERS: dict[str, type] = {"python": _PyLoader}
if getattr(yaml, "__with_libyaml__", False):  # pragma: no branch
    from yaml._yaml import CParser  # what yaml.cyaml's loaders are made of

    class _CLoader(_Composer, CParser, _Constructor, _Resolver):
        """Events from libyaml (C); composing and construction as in :class:`_PyLoader`."""

        def __init__(self, text: str):
            CParser.__init__(self, text)
            _Constructor.__init__(self)
            _Resolver.__init__(self)

    _LOADERS["c"] = _CLoader

#: Which parser produces the events: ``"c"`` (libyaml) when PyYAML has it, else ``"python"``.
DEFAULT_PARSER = "c" if "c" in _LOADERS else "python"


@dataclass(frozen=True)
class YamlDocument:
    """A loaded YAML document and where its parts were written.

    Attributes
    ----------
    data
        The document as plain Python values (dict, list, str, int, float, bool, None).
    source
        The file name (for messages).
    """

    data: Any
    source: str
    _root: Node | None = None

    def line(self, path: tuple[str | int, ...]) -> int | None:
        """1-based line of the key (str) or list item (int) at ``path``, or None when not found."""
        node = self._root
        line = None
        for part in path:
            if isinstance(node, MappingNode) and isinstance(part, str):
                for key, value in reversed(node.value):  # the last key wins, as after a merge
                    if isinstance(key, ScalarNode) and key.value == part:
                        line, node = key.start_mark.line + 1, value
                        break
                else:
                    return None
            elif isinstance(node, SequenceNode) and isinstance(part, int) and 0 <= part < len(node.value):
                node = node.value[part]
                line = node.start_mark.line + 1
            else:
                return None
        return line


def _char_at(text: str, mark: Any) -> str | None:
    lines = text.split("\n", mark.line + 1)
    if mark.line < len(lines) and mark.column < len(lines[mark.line]):
        return lines[mark.line][mark.column]
    return None


_INDENT = (
    "wrong indentation: this line is not aligned with the lines above it "
    "(the keys of one mapping, and the '- ' items of one list, must start in the same column)"
)


def _yaml_problem(exc: yaml.MarkedYAMLError, text: str) -> str:
    """The message of a YAML syntax error, in plain words (PyYAML's and libyaml's wordings alike)."""
    problem = exc.problem or exc.context or "syntax error"
    context = exc.context or ""
    if "cannot start any token" in problem:
        c = _char_at(text, exc.problem_mark) if exc.problem_mark else None
        if c == "\t":
            return "found character '\\t' that cannot start any token (indent with spaces: YAML does not allow tabs for indentation)"
        if c in ("@", "`"):
            return f"found character {c!r} that cannot start any token (a value that starts with {c} must be quoted)"
        return f"found character {quote(c)} that cannot start any token" if c else problem
    if "block" in context and ("expected <block end>" in problem or "did not find expected" in problem):
        return _INDENT
    if "mapping values are not allowed" in problem:
        return (
            "a ':' is not allowed here: the line is indented more than the key above it, "
            "or a value contains ': ' and must be quoted"
        )
    if "could not find expected ':'" in problem:
        return (
            "expected 'key: value': a line inside a mapping has no ':' "
            "(or it continues the line above and is indented wrongly)"
        )
    for opener, closer in (("[", "]"), ("{", "}")):
        if f"expected ',' or '{closer}'" in problem:
            return f"a flow collection '{opener}' is not closed: expected ',' or '{closer}'"
    if "while scanning a quoted scalar" in context and "end of stream" in problem:
        return "a quoted string is not closed"
    if "maximum nesting depth" in problem:  # libyaml's own bound (1000), met while it scans ahead
        return f"the YAML document is nested more than {MAX_NESTING_DEPTH} levels deep"
    if "could not determine a constructor for the tag" in problem:
        tag = problem.rsplit(" ", 1)[-1].replace("'tag:yaml.org,2002:", "'!!")
        return f"the tag {tag} is refused (rmms files use no YAML tags; nothing is constructed from them)"
    return problem


def parse_yaml_text(text: str, source: str, parser: str | None = None, node_limit: int | None = None) -> YamlDocument:
    """Parse one YAML document from text, with every check of :func:`load_yaml_document`.

    Parameters
    ----------
    text
        The document.
    source
        File name for messages.
    parser
        ``"c"`` (libyaml) or ``"python"``; default :data:`DEFAULT_PARSER`.
    node_limit
        Override of :data:`MAX_YAML_NODES` (tests).
    """
    if m := _NON_PRINTABLE.search(text):
        line = text.count("\n", 0, m.start()) + 1
        raise RmmsInputError(
            f"line {line}: invalid YAML: unacceptable character #x{ord(m.group()):04x} (control characters are not allowed)",
            source=source,
        )
    loader = _LOADERS[parser or DEFAULT_PARSER](text)
    if node_limit is not None:
        loader.node_limit = node_limit
    try:
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
    except RmmsInputError as exc:
        raise exc.with_context(source=source) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise RmmsInputError(f"{where}invalid YAML: {_yaml_problem(exc, text)}", source=source) from None
    except RecursionError:
        raise RmmsInputError("invalid YAML: the document is nested too deeply", source=source) from None
    except (yaml.YAMLError, ValueError, TypeError, OverflowError) as exc:
        raise RmmsInputError(f"invalid YAML: {exc}", source=source) from None
    finally:
        loader.dispose()
    return YamlDocument(data=data, source=source, _root=node)


def load_yaml_document(path: str | os.PathLike, parser: str | None = None) -> YamlDocument:
    """Load one YAML document safely, keeping where its keys and items were written (for messages).

    Raises
    ------
    RmmsInputError
        For a missing or unreadable file, a file over :data:`MAX_FILE_BYTES`,
        text that is not UTF-8 or has control characters, a syntax error (with
        line and column), a tag, a duplicate key, a recursive alias, a document
        of more than :data:`MAX_YAML_NODES` nodes or nested deeper than
        :data:`MAX_NESTING_DEPTH`.
    """
    source = str(path)
    raw = read_input_file(path, "a YAML file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise RmmsInputError(f"line {line}: not UTF-8 text (byte {exc.start}); save the file as UTF-8", source=source) from None
    del raw  # only the text is kept while the document is composed
    return parse_yaml_text(text, source, parser)


def load_yaml(path: str | os.PathLike) -> Any:
    """Load one YAML document safely: the data of :func:`load_yaml_document`."""
    return load_yaml_document(path).data
