"""Safe YAML loading that remembers where every key and value came from.

PyYAML's constructors drop line numbers; a task file error must name its
line, so this module composes the node graph with ``SafeLoader`` and builds
plain Python data alongside a map from key path to source position.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

KeyPath = tuple[str | int, ...]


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


def load_marked(path: Path) -> MarkedData:
    """Load one YAML file safely; raises TaskFileError on syntax errors or duplicate keys."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise TaskFileError([Problem(Mark(path, 1, 1), "", f"cannot read file: {exc.strerror}")]) from None
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        raise TaskFileError(
            [Problem(Mark(path, line, col), "", f"YAML syntax error: {exc.problem or exc}")]
        ) from None
    finally:
        loader.dispose()
    marks: dict[KeyPath, Mark] = {}
    problems: list[Problem] = []
    if node is None:
        return MarkedData({}, {(): Mark(path, 1, 1)})
    data = _build(node, (), path, marks, problems, loader)
    if problems:
        raise TaskFileError(problems)
    return MarkedData(data, marks)


def _mark(node: yaml.Node, path: Path) -> Mark:
    return Mark(path, node.start_mark.line + 1, node.start_mark.column + 1)


def _build(
    node: yaml.Node,
    key_path: KeyPath,
    file: Path,
    marks: dict[KeyPath, Mark],
    problems: list[Problem],
    loader: yaml.SafeLoader,
) -> Any:
    marks[key_path] = _mark(node, file)
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            key = loader.construct_object(key_node, deep=True)
            if not isinstance(key, str | int) or isinstance(key, bool):
                problems.append(
                    Problem(_mark(key_node, file), dotted(key_path), f"keys must be names, found {key!r}")
                )
                continue
            if key in out:
                problems.append(
                    Problem(
                        _mark(key_node, file),
                        dotted((*key_path, key)),
                        "duplicate key (the first one would be silently replaced)",
                    )
                )
                continue
            child = _build(value_node, (*key_path, key), file, marks, problems, loader)
            marks[(*key_path, key)] = _mark(key_node, file)
            out[key] = child
        return out
    if isinstance(node, yaml.SequenceNode):
        return [
            _build(item, (*key_path, i), file, marks, problems, loader)
            for i, item in enumerate(node.value)
        ]
    try:
        return loader.construct_object(node, deep=True)
    except yaml.constructor.ConstructorError as exc:
        problems.append(Problem(_mark(node, file), dotted(key_path), str(exc.problem)))
        return None
