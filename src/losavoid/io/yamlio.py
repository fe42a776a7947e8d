"""Reading YAML input files with one-line errors (scenario, sweep and certify files).

Input files may be hostile, so reading one is bounded before anything is built from it:

* at most :data:`MAX_FILE_BYTES` bytes, and the text must be UTF-8 (a UTF-8 byte-order
  mark is allowed); Latin-1, UTF-16 or binary files are refused, naming the first bad byte;
* at most :data:`MAX_DEPTH` levels of nested lists and mappings;
* at most :data:`MAX_NODES` values once aliases are expanded (``*name`` repeats what
  ``&name`` marked), so an alias bomb ("billion laughs") is refused before it is expanded;
* a key given twice in one mapping is an error (YAML itself says keys are unique);
* any value quoted in an error is shortened by :func:`shorten` to :data:`MAX_QUOTED` characters.
"""

from __future__ import annotations

from pathlib import Path

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from losavoid.io.inputfile import InputFileError, read_bounded

MAX_FILE_BYTES = 4 * 1024 * 1024  # 4 MiB: every real scenario, sweep or spec is a few kB
MAX_DEPTH = 64  # nested lists/mappings
MAX_NODES = 1_000_000  # values after alias expansion
MAX_QUOTED = 80  # characters of a value quoted in an error message
MERGE_TAG = "tag:yaml.org,2002:merge"


def clip(text: str, limit: int = MAX_QUOTED) -> str:
    """``text`` cut to ``limit`` characters, ``...`` marking a cut."""
    return text if len(text) <= limit else text[:limit] + "..."


def shown_path(path: str) -> str:
    """A field path as an error message shows it: as written when it is short and printable,
    else quoted and cut (a key from a hostile file may hold a newline)."""
    return path if path.isprintable() and len(path) <= MAX_QUOTED else shorten(path)


def shorten(value: object, limit: int = MAX_QUOTED) -> str:
    """``repr(value)``, cut to ``limit`` characters (``...`` and the full length appended).

    Large containers are summarised without building their whole repr.
    """
    if isinstance(value, list | tuple | dict | set) and len(value) > limit:
        return f"<{type(value).__name__} of {len(value)} items>"
    if isinstance(value, str | bytes) and len(value) > 4 * limit:
        value = value[: 4 * limit]  # the repr of the head is all that is shown
        text = repr(value)
        return text[:limit] + "..."
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


class _Refused(yaml.YAMLError):
    """A structural limit or rule broken while composing (line known)."""

    def __init__(self, problem: str, node_or_mark):
        super().__init__(problem)
        self.problem = problem
        self.problem_mark = getattr(node_or_mark, "start_mark", node_or_mark)


class BoundedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with the limits above: depth, expanded size and unique keys."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _Refused(
                    f"nested more than {MAX_DEPTH} levels deep", self.peek_event().start_mark
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def get_single_node(self):
        node = super().get_single_node()
        if node is not None:
            _check_expanded_size(node)
        return node

    def construct_mapping(self, node, deep=False):
        if isinstance(node, MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if not isinstance(key_node, ScalarNode) or key_node.tag == MERGE_TAG:
                    continue  # `<<: *base` merges; keys of one's own then override
                key = self.construct_object(key_node, deep=True)
                if key in seen:
                    raise _Refused(
                        f"key {shorten(key)} given twice (first at line {seen[key] + 1})",
                        key_node,
                    )
                seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def _check_expanded_size(root: Node) -> None:
    """Raise unless the document has at most MAX_NODES values with aliases expanded.

    Aliases make the node graph a DAG; the expanded size is computed once per distinct
    node (memoised, iterative), so a bomb is measured without being expanded.
    """
    size: dict[int, int] = {}
    stack: list[tuple[Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        key = id(node)
        if key in size and not children_done:
            continue
        if isinstance(node, ScalarNode):
            size[key] = 1
            continue
        kids = (
            [n for pair in node.value for n in pair]
            if isinstance(node, MappingNode)
            else list(node.value)
            if isinstance(node, SequenceNode)
            else []
        )
        if not children_done:
            size[key] = -1  # in progress (a recursive alias is counted as one value)
            stack.append((node, True))
            stack.extend((k, False) for k in kids if id(k) not in size)
            continue
        total = 1 + sum(max(size.get(id(k), 1), 1) for k in kids)
        if total > MAX_NODES:
            raise _Refused(
                f"more than {MAX_NODES:,} values once aliases are expanded (an alias bomb?)",
                node,
            )
        size[key] = total


def _decode(raw: bytes, path: str, error: type[Exception]) -> str:
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        raise error(
            f"{path}: not UTF-8 text: byte 0x{raw[err.start]:02x} at line {line} "
            "(save the file as UTF-8)"
        ) from None


def read_yaml(path: str | Path, error: type[Exception]) -> object:
    """The parsed content of a YAML file; any problem raises ``error`` with one line.

    Messages: ``{path}: cannot read: {reason}``, ``{path}: not UTF-8 text: ...``,
    ``{path}: too large: ...`` and ``{path}: not valid YAML at line N: {problem}``.
    """
    path = Path(path)
    name = clip(str(path), 200)
    try:
        raw = read_bounded(path, MAX_FILE_BYTES)  # a FIFO or a device is refused, never read
    except InputFileError as err:
        raise error(f"{name}: {err}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise error(
            f"{name}: too large: more than {MAX_FILE_BYTES:,} bytes (input files are a few kB)"
        )
    return parse_yaml(_decode(raw, name, error), name, error)


def parse_yaml(text: str, source: str, error: type[Exception]) -> object:
    """Parse YAML text with :class:`BoundedLoader`; any problem raises ``error`` (one line)."""
    loader = None
    try:
        loader = BoundedLoader(text)  # the reader checks the characters here
        return loader.get_single_data()
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise error(f"{source}: not valid YAML{where}: {clip(problem, 200)}") from None
    except RecursionError:
        raise error(f"{source}: not valid YAML: nested too deeply") from None
    except (ValueError, TypeError, OverflowError) as err:  # a constructor's own failure
        raise error(f"{source}: not valid YAML: {clip(str(err), 200)}") from None
    finally:
        if loader is not None:
            loader.dispose()
