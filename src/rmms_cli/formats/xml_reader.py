"""Reading untrusted XML (URDF, HRDF): one entry point, so that every XML format gets the same refusals.

:func:`parse_untrusted_xml` (bytes) and :func:`load_untrusted_xml` (a file)
return the root element of a document that has

* no document type declaration (``<!DOCTYPE ...>``, internal or ``SYSTEM`` /
  ``PUBLIC``), no entity definition and no external reference: the refusal is
  made by ``defusedxml`` on the *parsed* document (the parser's own DTD and
  entity events), so it holds whatever the encoding (UTF-8, UTF-16 or UTF-32,
  with or without a byte-order mark): no entity is ever expanded and nothing is
  ever fetched;
* at most :data:`rmms_cli.limits.MAX_FILE_BYTES` bytes,
  :data:`rmms_cli.limits.MAX_DOCUMENT_NODES` elements (counted while parsing)
  and :data:`rmms_cli.limits.MAX_NESTING_DEPTH` levels.

The text is decoded here, by the rules of the XML specification (appendix F:
byte-order mark, else the first bytes, else the ``encoding=`` of the XML
declaration, else UTF-8); an encoding Python does not know, or bytes that are
not valid in it, are a clean error. Errors name the file and, for malformed
XML, the line and column.
"""

from __future__ import annotations

import codecs
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping

from rmms_cli.errors import RmmsInputError, quote
from rmms_cli.limits import MAX_DOCUMENT_NODES, MAX_NESTING_DEPTH, read_input_file

__all__ = ["parse_untrusted_xml", "load_untrusted_xml", "decode_xml", "ElementCheck"]

#: (byte-order mark or first bytes of "<?", codec) in the order they must be tested (UTF-32 before UTF-16).
_SIGNATURES = (
    (codecs.BOM_UTF32_LE, "utf-32"),
    (codecs.BOM_UTF32_BE, "utf-32"),
    (codecs.BOM_UTF8, "utf-8-sig"),
    (codecs.BOM_UTF16_LE, "utf-16"),
    (codecs.BOM_UTF16_BE, "utf-16"),
    (b"\x3c\x00\x00\x00", "utf-32-le"),
    (b"\x00\x00\x00\x3c", "utf-32-be"),
    (b"\x3c\x00\x3f\x00", "utf-16-le"),
    (b"\x00\x3c\x00\x3f", "utf-16-be"),
)
_DECLARED = re.compile(rb"""\A<\?xml[^>]*?\sencoding\s*=\s*["']([A-Za-z0-9._\-]{1,40})["']""")
_FEED_CHARS = 1 << 16


def decode_xml(raw: bytes, source: str) -> str:
    """The text of an XML document, decoded as the XML specification says (see the module docstring).

    Raises
    ------
    RmmsInputError
        For an encoding Python does not know, or bytes that are not valid in the encoding.
    """
    encoding = None
    for signature, codec in _SIGNATURES:
        if raw.startswith(signature):
            encoding = codec
            break
    if encoding is None:
        m = _DECLARED.match(raw)
        encoding = m.group(1).decode("ascii") if m else "utf-8"
        try:
            info = codecs.lookup(encoding)
        except LookupError:
            raise RmmsInputError(f"unknown encoding {quote(encoding)} in the XML declaration; save the file as UTF-8", source=source) from None
        if not getattr(info, "_is_text_encoding", True):
            raise RmmsInputError(f"{quote(encoding)} in the XML declaration is not a text encoding; save the file as UTF-8", source=source)
        if info.name in ("utf-16", "utf-32"):  # declared, but no byte-order mark and no '<?' in it: not that encoding
            raise RmmsInputError(f"the XML declaration says {quote(encoding)} but the file does not start like it; save the file as UTF-8", source=source)
    try:
        return raw.decode(encoding)
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise RmmsInputError(f"line {line}: the bytes are not valid {encoding.upper()} (byte {exc.start}); save the file as UTF-8", source=source) from None
    except (UnicodeError, ValueError):  # a codec that fails without a position (punycode, idna): the same words, no line
        raise RmmsInputError(f"the bytes are not valid {encoding.upper()}, the encoding the XML declaration names; save the file as UTF-8", source=source) from None


#: ``check_element(tag, attrs, prefixes)``: see :func:`parse_untrusted_xml`.
ElementCheck = Callable[[str, dict[str, str], Mapping[str, str]], None]


class _CountingBuilder(ET.TreeBuilder):
    """A tree builder that stops at the element and depth limits while the document is parsed,
    and shows each element to ``check`` (with the namespace prefixes declared so far)."""

    def __init__(self, limit: int, check: ElementCheck | None = None):
        super().__init__()
        self.limit = limit
        self.check = check
        self.count = 0
        self.depth = 0
        self.prefixes: dict[str, str] = {}
        self.line: Callable[[], int] = lambda: 0

    def start_ns(self, prefix: str, uri: str) -> None:
        self.prefixes.setdefault(uri, prefix)

    def start(self, tag: str, attrs: dict[str, str]) -> ET.Element:
        self.count += 1
        self.depth += 1
        if self.count > self.limit:
            raise RmmsInputError(f"line {self.line()}: the document has more than {self.limit} elements")
        if self.depth > MAX_NESTING_DEPTH:
            raise RmmsInputError(f"line {self.line()}: elements are nested more than {MAX_NESTING_DEPTH} levels deep")
        if self.check is not None:
            try:
                self.check(tag, attrs, self.prefixes)
            except RmmsInputError as exc:
                raise RmmsInputError(f"line {self.line()}: {exc.message}", source=exc.source, key_path=exc.key_path) from None
        return super().start(tag, attrs)

    def end(self, tag: str) -> ET.Element:
        self.depth -= 1
        return super().end(tag)


def parse_untrusted_xml(
    raw: bytes,
    source: str,
    what: str = "XML file",
    check_text: Callable[[str], None] | None = None,
    element_limit: int = MAX_DOCUMENT_NODES,
    check_element: ElementCheck | None = None,
) -> ET.Element:
    """The root element of an untrusted XML document.

    Parameters
    ----------
    raw
        The file's bytes.
    source
        File name for error messages.
    what
        What the file should be (for messages), e.g. ``"URDF"``.
    check_text
        Called with the decoded text before it is parsed; raises
        :class:`RmmsInputError` to refuse.
    element_limit
        Largest number of elements (default :data:`rmms_cli.limits.MAX_DOCUMENT_NODES`).
    check_element
        Called while parsing at the start of every element, as
        ``check_element(tag, attrs, prefixes)``: the tag and attribute names as
        ElementTree writes them (``{uri}local`` for a name in a namespace), and
        ``prefixes`` mapping each namespace URI declared so far to the prefix
        the file first declared for it. Raises :class:`RmmsInputError` to refuse
        (e.g. xacro macros); the message gets the element's line in front.

    Raises
    ------
    RmmsInputError
        For a document type declaration, an entity definition or an external
        reference (refused by defusedxml while parsing), an unknown or wrong
        encoding, more elements than the limit, or malformed XML.
    """
    import defusedxml
    from defusedxml.ElementTree import DefusedXMLParser

    text = decode_xml(raw, source)
    if check_text is not None:
        check_text(text)
    builder = _CountingBuilder(element_limit, check_element)
    parser = DefusedXMLParser(target=builder, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    builder.line = lambda: parser.parser.CurrentLineNumber
    refused = f"DTDs, entities and external references are refused for safety (a {what} needs none of them)"
    try:
        for start in range(0, len(text), _FEED_CHARS):
            parser.feed(text[start : start + _FEED_CHARS])
        return parser.close()
    except RmmsInputError as exc:
        raise exc.with_context(source=source) from None
    except defusedxml.DTDForbidden:
        raise RmmsInputError(f"line {parser.parser.CurrentLineNumber}: the file has a document type declaration (<!DOCTYPE ...>); {refused}", source=source) from None
    except defusedxml.EntitiesForbidden as exc:
        raise RmmsInputError(f"line {parser.parser.CurrentLineNumber}: the file defines the entity {quote(exc.name)}; {refused}", source=source) from None
    except defusedxml.ExternalReferenceForbidden:
        raise RmmsInputError(f"line {parser.parser.CurrentLineNumber}: the file refers to an external entity; {refused}", source=source) from None
    except ET.ParseError as exc:
        line, col = exc.position
        reason = str(exc).split(":")[0]
        raise RmmsInputError(f"line {line}, column {col + 1}: invalid XML ({reason})", source=source) from None
    except (LookupError, ValueError, UnicodeError) as exc:  # pyexpat on odd input; never a traceback
        raise RmmsInputError(f"invalid XML ({type(exc).__name__}: {exc})", source=source) from None


def load_untrusted_xml(path: str | os.PathLike, what: str = "XML file", check_text: Callable[[str], None] | None = None) -> ET.Element:
    """Read an XML file (at most :data:`rmms_cli.limits.MAX_FILE_BYTES`) with :func:`parse_untrusted_xml`."""
    return parse_untrusted_xml(read_input_file(path, f"a {what} file"), str(path), what, check_text)
