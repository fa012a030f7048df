"""The XML document of a task-set file, down to its ``<task>`` elements.

Decodes bytes (BOM or XML declaration), parses with lxml inside a wrapper
element so that files without a root element (OCRA's own) parse too, and
refuses stray text and non-``<task>`` elements. The XML declaration and
DOCTYPE are blanked out rather than removed, and the wrapper's start tag is
put on the first line, so lxml's line numbers are those of the file.
"""

from __future__ import annotations

import codecs
import re

from lxml import etree

from ocra_drake.exceptions import TaskSetError

_DECL_RE = re.compile(r"\A\ufeff?\s*<\?xml\b.*?\?>", re.DOTALL)
_DOCTYPE_RE = re.compile(r"<!DOCTYPE\b[^\[>]*(?:\[.*?\])?\s*>", re.DOTALL)
_ENCODING_RE = re.compile(rb"\A\s*<\?xml\b[^>]*?\bencoding\s*=\s*[\"']([A-Za-z][\w.\-]*)[\"']")
_WRAPPER = "ocra-drake-task-file"
#: The elements a task set holds.
_ENTRY_TAGS = ("task", "constraint")
#: Top-level elements that set the controller or the verdict rather than add an entry
#: (``<controller strategy="..."/>``, ``<priority task="..." under="..." alpha="..."/>``,
#: ``<tolerance task="..." error="..."/>``, ``<verdict strictContact="..."/>``).
_SETTING_TAGS = ("controller", "priority", "robot", "tolerance", "verdict")
#: The largest task-set file read, bytes (2 MiB: OCRA's own files are under 20 kB and
#: :data:`MAX_ENTRIES` tasks written in full take about 0.5 MB). A larger file is
#: refused before it is parsed, so that reading stays bounded.
MAX_FILE_BYTES = 2 * 1024 * 1024
#: The most entries a task set may hold: tasks, contacts and constraints, a contact
#: set counting one per contact point, over all the files read together. The reader
#: and the validator do work linear in this number; a controller of 1000 entries
#: takes minutes to build.
MAX_ENTRIES = 1000


def _task_elements(text: str | bytes, file: str) -> list[etree._Element]:
    """The ``<task>`` and ``<constraint>`` elements of a task-set document, in file order.

    (:func:`_document_elements` also returns the setting elements.)
    """
    return _document_elements(text, file)[0]


def _document_elements(text: str | bytes, file: str):
    """(entries, settings): the ``<task>`` and ``<constraint>`` elements of a task-set
    document, and its ``<controller>`` and ``<priority>`` elements, in file order.

    They may be top-level siblings (no root element) or the children of one
    root element of any name.

    Raises:
        TaskSetError: The text is not well-formed XML, holds text or
            elements other than ``<task>`` between the tasks, or no task.
    """
    wrapper, last_line = _parse_xml(text, file)
    elements = [c for c in wrapper if isinstance(c.tag, str)]
    container = wrapper
    if len(elements) == 1 and elements[0].tag not in _ENTRY_TAGS:
        container = elements[0]
    _check_no_stray_text(wrapper, last_line, file)
    if container is not wrapper:
        _check_no_stray_text(container, last_line, file)
    tasks, settings = [], []
    for child in container:
        if not isinstance(child.tag, str):
            continue
        if child.tag in _SETTING_TAGS:
            settings.append(child)
            continue
        if child.tag not in _ENTRY_TAGS:
            raise TaskSetError(
                f"unexpected element <{child.tag}>: a task set holds only <task>, "
                "<constraint>, <controller> and <priority> elements",
                file=file,
                line=child.sourceline,
            )
        tasks.append(child)
        if len(tasks) > MAX_ENTRIES:
            raise TaskSetError(
                f"too many entries: more than {MAX_ENTRIES} <task> and <constraint> elements "
                f"(this is entry {len(tasks)}); a task set holds at most {MAX_ENTRIES}",
                file=file,
                line=child.sourceline,
            )
        if len(settings) > MAX_ENTRIES:
            raise TaskSetError(
                f"too many setting elements: more than {MAX_ENTRIES} <controller>, <priority>, "
                "<tolerance> and <verdict> elements",
                file=file,
                line=child.sourceline,
            )
    if not tasks and not settings:
        raise TaskSetError(
            "the task set is empty: no <task> element", file=file, line=container.sourceline
        )
    return tasks, settings


def _decode(data: bytes, file: str) -> str:
    boms = (
        (codecs.BOM_UTF8, "utf-8-sig"),
        (codecs.BOM_UTF32_LE, "utf-32"),
        (codecs.BOM_UTF32_BE, "utf-32"),
        (codecs.BOM_UTF16_LE, "utf-16"),
        (codecs.BOM_UTF16_BE, "utf-16"),
    )
    encoding = next((name for bom, name in boms if data.startswith(bom)), None)
    if encoding is None:
        match = _ENCODING_RE.match(data)
        encoding = match.group(1).decode("ascii") if match else "utf-8"
    try:
        return data.decode(encoding)
    except LookupError:
        raise TaskSetError(
            f"unknown encoding {encoding!r} in the XML declaration", file=file, line=1
        ) from None
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise TaskSetError(
            f"not valid {encoding} text (byte {data[e.start : e.start + 1]!r}); "
            'declare the file\'s encoding in <?xml ... encoding="..."?>',
            file=file,
            line=line,
        ) from None


def _blank(match: re.Match) -> str:
    """Replaces a match by spaces, keeping its newlines (and so line numbers)."""
    return re.sub(r"[^\n]", " ", match.group(0))


def check_size(size: int, file: str) -> None:
    """Refuses a file (or text) of more than :data:`MAX_FILE_BYTES` bytes.

    Raises:
        TaskSetError: naming the file, its size and the limit.
    """
    if size > MAX_FILE_BYTES:
        raise TaskSetError(
            f"the file is {size} bytes, more than the {MAX_FILE_BYTES} bytes "
            f"({MAX_FILE_BYTES // (1024 * 1024)} MiB) a task set may take (at most "
            f"{MAX_ENTRIES} entries)",
            file=file,
        )


def _parse_xml(text: str | bytes, file: str) -> tuple[etree._Element, int]:
    """Parses the text inside a wrapper element; returns it and the last line."""
    size = len(text)
    if isinstance(text, str) and size <= MAX_FILE_BYTES:
        size = len(text.encode("utf-8", errors="replace"))
    check_size(size, file)
    if isinstance(text, bytes):
        text = _decode(text, file)
    text = _DECL_RE.sub(_blank, text, count=1)
    text = _DOCTYPE_RE.sub(_blank, text, count=1)
    start = f"<{_WRAPPER}>"
    wrapped = f"{start}{text}</{_WRAPPER}>"
    parser = etree.XMLParser(
        resolve_entities=False, no_network=True, load_dtd=False, remove_blank_text=False
    )
    try:
        root = etree.fromstring(wrapped, parser)
    except etree.XMLSyntaxError as e:
        line = e.lineno
        column = e.position[1] if e.position else None
        if line == 1 and column is not None:
            column = max(1, column - len(start))
        message = re.sub(r", line \d+, column \d+\Z", "", e.msg or str(e))
        message = re.sub(
            rf"Opening and ending tag mismatch: {_WRAPPER} line \d+ and (\S+)",
            r"closing tag </\1> without a matching start tag",
            message,
        )
        message = re.sub(
            rf"Opening and ending tag mismatch: (\S+) line (\d+) and {_WRAPPER}",
            r"<\1> (opened at line \2) is never closed",
            message,
        )
        message = message.replace(_WRAPPER, "document")
        where = f" (column {column})" if column is not None else ""
        raise TaskSetError(f"not well-formed XML: {message}{where}", file=file, line=line) from None
    return root, text.count("\n") + 1


def _line_after(nxt, parent, last_line: int) -> int:
    """Line where what follows a child of ``parent`` starts: ``nxt``, the next
    child, or (``nxt`` None) the closing tag of ``parent``."""
    return nxt.sourceline if nxt is not None else _close_line(parent, last_line)


def _close_line(element, last_line: int) -> int:
    """Line of the end of ``element`` (its closing tag)."""
    parent = element.getparent()
    if parent is None:
        return last_line
    after = _line_after(element.getnext(), parent, last_line)
    return after - (element.tail or "").count("\n")


def _check_no_stray_text(parent, last_line: int, file: str) -> None:
    """Refuses text between the tasks (XML would refuse it outside a root)."""
    pieces = [(parent.text, parent[0] if len(parent) else None)]
    pieces += [(child.tail, child.getnext()) for child in parent]
    for text, nxt in pieces:
        if not text or not text.strip():
            continue
        start = len(text) - len(text.lstrip())
        line = _line_after(nxt, parent, last_line) - text[start:].count("\n")
        raise TaskSetError(
            f"unexpected text {text.strip()[:40]!r} outside any <task>", file=file, line=line
        )
