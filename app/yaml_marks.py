"""Safe, bounded YAML loading that remembers where every key and value came from.

PyYAML's constructors drop line numbers; a task file error must name its
line, so this module composes the node graph and builds plain Python data
alongside a map from key path to source position.

The pipeline is bytes -> text (``app.yaml_source``: size, encoding, characters)
-> events (libyaml's C parser when present, else PyYAML's) -> nodes (PyYAML's
composer, bounded in depth and count) -> data + marks (built here, bounded in
depth and in the size of the data once aliases are expanded). Every failure on
the way is a Problem in a TaskFileError: nothing a file holds ends in a
traceback, a hang or unbounded memory.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import GeneratorType
from typing import Any

import yaml
from yaml.composer import Composer
from yaml.constructor import ConstructorError, SafeConstructor
from yaml.resolver import Resolver

from app.yaml_source import SourceError, check_printable, position, read_source

KeyPath = tuple[str | int, ...]

MAX_DEPTH = 64
"""Nesting levels of mappings and lists, also counted through aliases. The shipped task
data nests 5 deep; 64 leaves room for any hand-written structure while keeping the
recursive composer, builder, merge and validation far from Python's recursion limit."""

MAX_VALUES = 20_000
"""Values (scalars, mappings, lists) in one load: a task file and all its includes
together, counted once as parsed and once as built with aliases expanded. A shipped
task with its libraries holds about 500. This bounds a long list, an include fan-out and
an alias bomb ("billion laughs") alike, and is reached in a fraction of a second."""

_MERGE_TAG = "tag:yaml.org,2002:merge"
_PLAIN_COLLECTION_TAGS = {"tag:yaml.org,2002:map", "tag:yaml.org,2002:seq"}
# Tags the resolver gives the plain scalars `<<` and `=` out of key position; as values
# they are just text (PyYAML has no constructor for them).
_TEXT_TAGS = {_MERGE_TAG, "tag:yaml.org,2002:value"}
_SHOWN_CHARS = 40


@dataclass(frozen=True, slots=True)
class Mark:
    """A position in a source file, 1-based as editors show it."""

    file: Path
    line: int
    col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


@dataclass(frozen=True, slots=True)
class Problem:
    """One error in a task file: where, which key, what is wrong."""

    mark: Mark
    key_path: str
    message: str

    def __str__(self) -> str:
        where = f"{self.key_path}: " if self.key_path else ""
        return f"{self.mark}: {where}{self.message}"


class TaskFileError(Exception):
    """A task file (or a file it includes) is invalid; ``problems`` lists every error."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = sorted(problems, key=lambda p: (str(p.mark.file), p.mark.line, p.mark.col))
        super().__init__("\n".join(str(p) for p in self.problems))

    def __reduce__(self) -> tuple[type[TaskFileError], tuple[list[Problem]]]:
        # A worker process's error reaches the parent pickled: rebuild it from its problems, not its message.
        return (TaskFileError, (self.problems,))


def dotted(path: KeyPath) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


@dataclass
class MarkedData:
    """Plain YAML data plus the source mark of each key path (``()`` is the document)."""

    data: Any
    marks: dict[KeyPath, Mark]


@dataclass
class Budget:
    """What one load (a file and its includes) has used of MAX_VALUES."""

    parsed: int = 0
    built: int = 0

    def spent(self) -> bool:
        return max(self.parsed, self.built) > MAX_VALUES


class _LimitExceeded(Exception):
    def __init__(self, mark: Any, message: str, key_path: KeyPath = ()) -> None:
        super().__init__(message)
        self.mark = mark
        self.message = message
        self.key_path = key_path


if getattr(yaml, "__with_libyaml__", False):
    from yaml._yaml import CParser

    class _Events(Composer, CParser, SafeConstructor, Resolver):
        """libyaml's C parser for the events (15x faster than PyYAML's), PyYAML's own
        composer on top of them so that composing can be bounded (the C composer cannot)."""

        def __init__(self, text: str) -> None:
            CParser.__init__(self, text)
            Composer.__init__(self)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)

else:  # pragma: no cover - PyYAML without libyaml
    from yaml.parser import Parser
    from yaml.reader import Reader
    from yaml.scanner import Scanner

    class _Events(Reader, Scanner, Parser, Composer, SafeConstructor, Resolver):  # type: ignore[no-redef]
        def __init__(self, text: str) -> None:
            Reader.__init__(self, text)
            Scanner.__init__(self)
            Parser.__init__(self)
            Composer.__init__(self)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)


class _BoundedLoader(_Events):
    """Composes nodes, aborting as soon as the nesting or the count passes its limit."""

    def __init__(self, text: str, budget: Budget) -> None:
        super().__init__(text)
        self._budget = budget
        self._depth = 0

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node:
        self._budget.parsed += 1
        if self._budget.parsed > MAX_VALUES:
            raise _LimitExceeded(self.peek_event().start_mark, _too_many("written"))
        if self._depth >= MAX_DEPTH:
            raise _LimitExceeded(self.peek_event().start_mark, _too_deep(""))
        self._depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def load_marked(path: Path, budget: Budget | None = None) -> MarkedData:
    """Load one YAML file safely (an empty file is an empty mapping); raises
    TaskFileError on an unreadable file, bad text, syntax errors, duplicate keys
    or a limit passed."""
    try:
        text = read_source(path)
    except SourceError as exc:
        raise TaskFileError([Problem(Mark(path, exc.line or 1, exc.col or 1), "", exc.message)]) from None
    return parse_marked(text, path, budget)


def parse_marked(text: str, file: Path, budget: Budget | None = None, *,
                 empty: Callable[[], Any] = dict) -> MarkedData:
    """Parse YAML ``text`` whose marks name ``file``; a document with no content gives
    ``empty()``. Raises TaskFileError."""
    budget = budget if budget is not None else Budget()
    try:
        check_printable(text)
    except SourceError as exc:
        raise TaskFileError([Problem(Mark(file, exc.line or 1, exc.col or 1), "", exc.message)]) from None
    loader = _BoundedLoader(text, budget)
    try:
        node = loader.get_single_node()
    except yaml.MarkedYAMLError as exc:
        raise TaskFileError([_syntax_problem(exc, file)]) from None
    except yaml.reader.ReaderError as exc:  # check_printable already rejects these; kept as a net
        line, col = position(text, exc.position)
        raise TaskFileError([Problem(Mark(file, line, col), "", f"not allowed in YAML text: {exc.reason}")]) from None
    except _LimitExceeded as exc:
        raise TaskFileError([Problem(_position(exc.mark, file), "", exc.message)]) from None
    if node is None:
        return MarkedData(empty(), {(): Mark(file, 1, 1)})
    builder = _Builder(file, loader, budget)
    try:
        data = builder.build(node, (), 0)
    except _LimitExceeded as exc:
        builder.problems.append(Problem(_position(exc.mark, file), dotted(exc.key_path), exc.message))
        raise TaskFileError(builder.problems) from None
    if builder.problems:
        raise TaskFileError(builder.problems)
    return MarkedData(data, builder.marks)


def _syntax_problem(exc: yaml.MarkedYAMLError, file: Path) -> Problem:
    mark = exc.problem_mark or exc.context_mark
    message = f"YAML syntax error: {exc.problem or exc.context or 'cannot parse'}"
    context = exc.context_mark
    if exc.problem and exc.context and context is not None:
        message += f" ({exc.context} at line {context.line + 1}, column {context.column + 1})"
    return Problem(_position(mark, file) if mark else Mark(file, 1, 1), "", message)


def _position(mark: Any, file: Path) -> Mark:
    return Mark(file, mark.line + 1, mark.column + 1)


def _too_many(how: str) -> str:
    return (f"more than {MAX_VALUES} values {how} (the limit for a task file and its includes; "
            "an alias that repeats a large value many times counts every copy)")


def _too_deep(how: str) -> str:
    return f"nested more than {MAX_DEPTH} levels deep{how}"


def _shown(text: str) -> str:
    return repr(text if len(text) <= _SHOWN_CHARS else text[:_SHOWN_CHARS] + "...")


@dataclass
class _Builder:
    """Builds plain data and marks from a node graph. Aliases are expanded into fresh
    containers (so merging and overrides never change two places at once), which is
    why their expanded size and depth are counted here."""

    file: Path
    loader: _BoundedLoader
    budget: Budget
    marks: dict[KeyPath, Mark] = field(default_factory=dict)
    problems: list[Problem] = field(default_factory=list)
    _open: set[int] = field(default_factory=set)  # ids of the collections being built (cycle check)

    def problem(self, node: yaml.Node, key_path: KeyPath, message: str) -> None:
        self.problems.append(Problem(_position(node.start_mark, self.file), dotted(key_path), message))

    def build(self, node: yaml.Node, key_path: KeyPath, depth: int) -> Any:
        self.budget.built += 1
        if self.budget.built > MAX_VALUES:
            raise _LimitExceeded(node.start_mark, _too_many("once aliases are expanded"), key_path)
        if depth > MAX_DEPTH:
            raise _LimitExceeded(node.start_mark, _too_deep(" once aliases are expanded"), key_path)
        self.marks[key_path] = _position(node.start_mark, self.file)
        if isinstance(node, yaml.ScalarNode):
            return self.scalar(node, key_path)
        if id(node) in self._open:
            self.problem(node, key_path, "recursive alias: this value contains itself")
            return None
        if node.tag not in _PLAIN_COLLECTION_TAGS:
            self.problem(node, key_path, f"the tag {node.tag!r} is not supported here; write a plain "
                         f"{'mapping' if isinstance(node, yaml.MappingNode) else 'list'}")
            return None
        self._open.add(id(node))
        try:
            if isinstance(node, yaml.MappingNode):
                return self.mapping(node, key_path, depth)
            return [self.build(item, (*key_path, i), depth + 1) for i, item in enumerate(node.value)]
        finally:
            self._open.discard(id(node))

    def scalar(self, node: yaml.ScalarNode, key_path: KeyPath) -> Any:
        """The scalar's value; a value its tag cannot take is a problem, never an exception."""
        if node.tag in _TEXT_TAGS:
            return node.value
        # The tag's constructor is called directly: construct_object would cache a failure
        # as a "recursive node" and report an alias of a bad value wrongly.
        constructors = self.loader.yaml_constructors
        constructor = constructors.get(node.tag, constructors[None])
        try:
            value = constructor(self.loader, node)
        except ConstructorError as exc:
            self.problem(node, key_path, str(exc.problem))
            return None
        except Exception as exc:  # noqa: BLE001 - PyYAML's constructors fail on bad text in undocumented
            # ways (ValueError, KeyError for `!!bool x`, AttributeError for `!!timestamp x`): all are this value's.
            self.problem(node, key_path, _bad_scalar(node, exc))
            return None
        if isinstance(value, GeneratorType):  # a collection tag on a scalar, e.g. `!!set x`
            self.problem(node, key_path, f"the tag {node.tag!r} needs a mapping or a list, not a single value")
            return None
        return value

    def mapping(self, node: yaml.MappingNode, key_path: KeyPath, depth: int) -> dict[Any, Any]:
        own: dict[Any, Any] = {}
        merges: list[yaml.Node] = []
        for key_node, value_node in node.value:
            if key_node.tag == _MERGE_TAG and isinstance(key_node, yaml.ScalarNode):
                if merges:
                    self.problem(key_node, key_path, "duplicate merge key '<<' (give one << with a list)")
                else:
                    merges.append(value_node)
                continue
            key = self.key(key_node, key_path)
            if key is None:
                continue
            if key in own:
                self.problem(key_node, (*key_path, key), "duplicate key (the first one would be silently replaced)")
                continue
            own[key] = self.build(value_node, (*key_path, key), depth + 1)
            self.marks[(*key_path, key)] = _position(key_node.start_mark, self.file)
        if not merges:
            return own
        merged = self.merged(merges[0], key_path, depth, own)
        return {**merged, **own}

    def key(self, node: yaml.Node, key_path: KeyPath) -> str | None:
        """A mapping key: text only. Every mapping of a task or hardware file is keyed by names,
        and the checks downstream rely on that (``1:`` would be the int 1, ``yes:`` True)."""
        if not isinstance(node, yaml.ScalarNode):
            kind = "mapping" if isinstance(node, yaml.MappingNode) else "list"
            self.problem(node, key_path, f"keys must be names, found a {kind}")
            return None
        problems = len(self.problems)
        key = self.scalar(node, key_path)
        if len(self.problems) > problems:
            return None
        if not isinstance(key, str):
            self.problem(node, key_path, f"keys must be names, found {key!r} (quote it to use it as a name)")
            return None
        return key

    def merged(self, value: yaml.Node, key_path: KeyPath, depth: int, own: dict[Any, Any]) -> dict[Any, Any]:
        """The entries a YAML merge key (``<<: *base`` or ``<<: [*a, *b]``) brings in: each
        keeps the mark of where it is written; the mapping's own keys win, then earlier sources."""
        sources = value.value if isinstance(value, yaml.SequenceNode) else [value]
        if not all(isinstance(s, yaml.MappingNode) for s in sources):
            self.problem(value, key_path, "a merge key '<<' takes a mapping or a list of mappings "
                         "(e.g. <<: *defaults)")
            return {}
        out: dict[Any, Any] = {}
        for source in sources:
            mine, self.marks = self.marks, {}
            try:
                data = self.build(source, key_path, depth)
            finally:
                theirs, self.marks = self.marks, mine
            taken = {key for key in (data or {}) if key not in own and key not in out}
            out.update({key: item for key, item in (data or {}).items() if key in taken})
            at = len(key_path)
            self.marks.update({p: m for p, m in theirs.items() if len(p) > at and p[at] in taken})
        return out


def _bad_scalar(node: yaml.ScalarNode, exc: Exception) -> str:
    kind = node.tag.rsplit(":", 1)[-1]
    digits = sum(c.isdigit() for c in node.value)
    if kind == "int" and digits > sys.get_int_max_str_digits() > 0:
        return f"an integer of {digits} digits is too long (at most {sys.get_int_max_str_digits()})"
    # datetime says what is wrong with a date ("month must be in 1..12"); int() and
    # float() only repeat the text.
    reason = f" ({exc})" if kind == "timestamp" and isinstance(exc, ValueError) and str(exc) else ""
    return f"{_shown(node.value)} is not a valid {kind}{reason}"
