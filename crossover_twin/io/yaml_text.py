"""The one YAML loader of the project: every YAML file crossover_twin reads goes through
:func:`parse_yaml` (site, degradation, vehicles, sensors.yaml, twin params, sweep specs, bag
metadata, state files, bad-input cases).

It is PyYAML's safe loader (plain data only) with three refusals, each one line naming the file
and the line:

* **duplicate keys** in one mapping (``gap_mm: 1.0`` then ``gap_mm: 40.0``): PyYAML keeps the
  last silently; keys brought in by a ``<<`` merge may still be overridden, as YAML intends;
* **alias expansion** beyond :data:`MAX_NODES` nodes or :data:`MAX_ALIASES` alias references:
  the composer counts, while it reads, the nodes the document would have with every alias
  copied out, and stops at the limit, so a "billion laughs" document (nine anchors of nine
  aliases each) is refused after a few hundred events instead of being walked for hours by
  whatever validates it;
* **recursive aliases** (an anchor used inside itself, ``&a [*a]``): no configuration is a cycle.

Syntax errors give ``FILE: not valid YAML at line N (problem)``.
"""

from __future__ import annotations

from typing import Any

import yaml
from yaml.composer import Composer, ComposerError
from yaml.constructor import ConstructorError, SafeConstructor
from yaml.events import AliasEvent
from yaml.nodes import MappingNode, Node
from yaml.parser import Parser
from yaml.reader import Reader
from yaml.resolver import Resolver
from yaml.scanner import Scanner

from crossover_twin.errors import ConfigError, TwinError, shown

MAX_NODES = 200_000
"""Nodes a document may have with every alias expanded (the shipped site file has ~3000)."""
MAX_ALIASES = 1_000
"""Alias references (``*name``) a document may hold."""

_MERGE_TAG = "tag:yaml.org,2002:merge"


class _Refused(yaml.YAMLError):
    """A document the strict loader refuses; ``line`` is 1-based (0: unknown)."""

    def __init__(self, message: str, line: int) -> None:
        super().__init__(message)
        self.message = message
        self.line = line


class _Strict(Composer, SafeConstructor):
    """The refusals, on PyYAML's composer and safe constructor: duplicate keys, recursive aliases
    and alias expansion beyond :data:`MAX_NODES` nodes / :data:`MAX_ALIASES` aliases (see the
    module docstring). Mixed with a reader/scanner/parser below."""

    _expanded = 0
    _aliases = 0
    _sizes: dict[int, int]

    def compose_document(self) -> Node | None:
        self._expanded = 0
        self._aliases = 0
        self._sizes = {}
        return super().compose_document()

    def compose_node(self, parent: Node | None, index: Any) -> Node | None:
        event = self.peek_event()
        line = event.start_mark.line + 1 if event.start_mark is not None else 0
        if isinstance(event, AliasEvent):
            target = self.anchors.get(event.anchor)
            if target is not None:
                size = self._sizes.get(id(target))
                if size is None:
                    raise _Refused(
                        f"alias *{shown(event.anchor)[1:-1]} is used inside its own anchor "
                        "(allowed: no recursive aliases)",
                        line,
                    )
                self._aliases += 1
                if self._aliases > MAX_ALIASES:
                    raise _Refused(f"more than {MAX_ALIASES} aliases (allowed: at most {MAX_ALIASES})", line)
                self._grow(size, line, event.anchor)
            return super().compose_node(parent, index)
        before = self._expanded
        self._grow(1, line, None)
        node = super().compose_node(parent, index)
        if node is not None:
            self._sizes[id(node)] = self._expanded - before
        return node

    def _grow(self, n: int, line: int, anchor: str | None) -> None:
        self._expanded += n
        if self._expanded > MAX_NODES:
            via = f"alias *{shown(anchor)[1:-1]} expands" if anchor is not None else "document expands"
            raise _Refused(
                f"{via} to more than {MAX_NODES} nodes (allowed: at most {MAX_NODES} nodes "
                "with every alias expanded)",
                line,
            )

    def construct_mapping(self, node: MappingNode, deep: bool = False) -> dict[Any, Any]:
        if isinstance(node, MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _value in node.value:
                if key_node.tag == _MERGE_TAG:
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: the base class reports it
                    continue
                line = key_node.start_mark.line + 1
                if first is not None:
                    raise _Refused(
                        f"duplicate key {shown(key)} (first at line {first}; allowed: each key once "
                        "per mapping)",
                        line,
                    )
                seen[key] = line
        return super().construct_mapping(node, deep=deep)


class StrictSafeLoader(_Strict, Reader, Scanner, Parser, Resolver):
    """``yaml.SafeLoader`` (pure Python) with the refusals of :class:`_Strict`."""

    def __init__(self, stream: Any) -> None:
        Reader.__init__(self, stream)
        Scanner.__init__(self)
        Parser.__init__(self)
        Composer.__init__(self)
        SafeConstructor.__init__(self)
        Resolver.__init__(self)
        self._sizes = {}


_StrictCLoader: type[_Strict] | None = None
if yaml.__with_libyaml__:
    from yaml.cyaml import CParser

    class _StrictCLoaderImpl(_Strict, CParser, Resolver):
        """The same loader on libyaml's parser (about 5x faster on the site file): the events
        come from C; the composer, its refusals and the constructor are the same Python code."""

        def __init__(self, stream: Any) -> None:
            CParser.__init__(self, stream)
            Composer.__init__(self)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)
            self._sizes = {}

    _StrictCLoader = _StrictCLoaderImpl


def parse_yaml(text: str, source: str, error: type[TwinError] = ConfigError) -> Any:
    """The data of one YAML document ``text`` read from ``source`` (a file name, for messages).

    Anything refused raises ``error`` (a :class:`TwinError` class) with one line:
    ``SOURCE: line N: duplicate key 'gap_mm' (first at line 2; allowed: each key once per
    mapping)``, ``SOURCE: not valid YAML at line N (problem)``.
    """
    if _StrictCLoader is not None and not Reader.NON_PRINTABLE.search(text):
        c_loader = _StrictCLoader(text)
        try:
            return c_loader.get_single_data()
        except _Refused as exc:
            where = f"line {exc.line}: " if exc.line else ""
            raise error(f"{source}: {where}{exc.message}") from None
        except (yaml.YAMLError, RecursionError):
            pass  # the pure-Python loader below gives the message (its wording, its marks)
        finally:
            c_loader.dispose()
    loader = None
    try:
        loader = StrictSafeLoader(text)  # the reader refuses control characters here already
        return loader.get_single_data()
    except _Refused as exc:
        where = f"line {exc.line}: " if exc.line else ""
        raise error(f"{source}: {where}{exc.message}") from None
    except RecursionError:
        raise error(f"{source}: nested too deeply (allowed: a configuration document)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or getattr(exc, "reason", None)  # ReaderError: reason
        if isinstance(exc, ComposerError | ConstructorError) and not problem:
            problem = str(exc)
        what = f" ({' '.join(str(problem).split())[:80]})" if problem else ""
        raise error(f"{source}: not valid YAML{where}{what}") from None
    finally:
        if loader is not None:
            loader.dispose()
