"""Reading a scenario's YAML without trusting it: UTF-8 text of bounded size, bounded nesting,
each key once in a mapping, aliases (`*name`) only as long as the document they expand to
stays small.

PyYAML shares an aliased node instead of copying it, so a "billion laughs" file loads in
kilobytes; it is everything after (a repr in a message, json.dumps, str()) that expands it.
So the budget is on the expanded size: the number of nodes the document would have with every
alias written out.
"""

from __future__ import annotations

import re
import reprlib
from typing import Any

import yaml

MAX_FILE_BYTES = 1_000_000
MAX_DEPTH = 64  # nesting of mappings and lists (the deepest shipped scenario: 5)
MAX_EXPANDED_NODES = 100_000  # nodes with every alias expanded (the largest shipped scenario: ~500)


class UnsafeYaml(ValueError):
    """The document is valid YAML but over a budget; `where` is a line or '(file)'."""

    def __init__(self, where: str, expected: str):
        super().__init__(expected)
        self.where, self.expected = where, expected


class _Loader(yaml.SafeLoader):
    """SafeLoader with a nesting limit while composing (PyYAML composes recursively: a
    50 000-deep document would end in RecursionError) and an expanded-size budget."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise UnsafeYaml(f"line {mark.line + 1}", f"nesting at most {MAX_DEPTH} levels deep")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        # PyYAML keeps the last of two equal keys: a second `duration:` would win silently
        seen = set()
        for key_node, _ in node.value:
            if isinstance(key_node, yaml.ScalarNode) and key_node.tag != "tag:yaml.org,2002:merge":
                key = (key_node.tag, key_node.value)
                if key in seen:
                    raise UnsafeYaml(
                        f"line {key_node.start_mark.line + 1}",
                        f"each key once in a mapping, got {short_repr(key_node.value)} again",
                    )
                seen.add(key)
        return super().construct_mapping(node, deep=deep)

    def get_single_node(self):
        node = super().get_single_node()
        if node is not None:
            _check_expanded_size(node)
        return node


class _Dumper(yaml.SafeDumper):
    """SafeDumper that quotes what _Loader would read as another type (the string "1e3")."""


# Numbers as in YAML 1.2's core schema (the editors' schema reads them so): 1e3, -2E-5 and 1.5e3
# are floats, 0o17 an int; YAML 1.1's forms, which PyYAML reads alone, are not numbers: 1:30
# (90, sexagesimal), 3_0 (30), 017 (octal 15). So `kp: 1e3` is a number, `duration: 1:30` a string
# (refused where a number is expected, not 90 s)
_INT = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT = re.compile(
    r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"  # 1.5, .5, 5., 1e3, -2E-5
    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
)


def _construct_int(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
    text = loader.construct_scalar(node)
    if text.startswith(("0o", "0x")):
        return int(text[2:], 8 if text[1] == "o" else 16)
    return int(text, 10)  # (017 is 17, as in YAML 1.2)


for _cls in (_Loader, _Dumper):
    _cls.yaml_implicit_resolvers = {
        first: [(tag, rx) for tag, rx in resolvers if tag not in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    _cls.add_implicit_resolver("tag:yaml.org,2002:int", _INT, list("-+0123456789"))
    _cls.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))
_Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)


def safe_dump(data: Any, **kw: Any) -> str:
    """yaml.safe_dump (kw: its options) whose text safe_load reads back as `data`."""
    return yaml.dump(data, Dumper=_Dumper, **kw)


def _check_expanded_size(root: yaml.Node) -> None:
    """Post-order over the node graph with every node's expanded size memoised (iterative:
    aliases can make the expanded depth far exceed the written one)."""
    sizes: dict[int, int] = {}
    active: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            active.discard(key)
            n = 1 + sum(sizes[id(c)] for c in _children(node))
            if n > MAX_EXPANDED_NODES:
                raise UnsafeYaml(
                    f"line {node.start_mark.line + 1}",
                    f"aliases that expand to at most {MAX_EXPANDED_NODES} values, got more",
                )
            sizes[key] = n
        elif key not in sizes:
            if key in active:
                raise UnsafeYaml(f"line {node.start_mark.line + 1}", "no alias to a node it is inside of (a cycle)")
            active.add(key)
            stack.append((node, True))
            stack.extend((c, False) for c in _children(node) if id(c) not in sizes)


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def safe_load(text: str) -> Any:
    """yaml.safe_load with the budgets above. Raises yaml.YAMLError or UnsafeYaml."""
    loader = _Loader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def decode(data: bytes) -> str:
    """The file's bytes as text; UnsafeYaml when too large or not UTF-8."""
    if len(data) > MAX_FILE_BYTES:
        raise UnsafeYaml("(file)", f"a scenario file under {MAX_FILE_BYTES // 1000} kB, got {len(data)} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise UnsafeYaml(f"line {line}", f"UTF-8 text, got byte {data[e.start]:#04x} at offset {e.start}") from None


_short = reprlib.Repr()
_short.maxlevel, _short.maxlist, _short.maxdict, _short.maxtuple = 2, 4, 4, 4
_short.maxstring, _short.maxother, _short.maxlong = 60, 60, 40


def short_repr(value: Any) -> str:
    """repr for messages, cut short: never expands a huge or deeply shared value."""
    return _short.repr(value)
