"""Checking YAML text against a typed schema before Drake's loader reads it.

``yaml_load_typed`` reports a schema mismatch without the field path or the line; the
checks here walk the YAML node tree next to the schema (dataclasses, and Drake's own
config structs, which list ``__fields__``) and raise a ConfigError naming the source,
the dotted field path, what was expected and, for a file, the line.
"""

# No `from __future__ import annotations`: the checks read the schemas' field types.
import dataclasses
import typing
from pathlib import Path

from drake_handmpc.core.errors import ConfigError


def resolve_string_annotations(cls) -> None:
    """Turns string field annotations of a dataclass tree into real types, in place.

    ``yaml_load_typed`` reads ``dataclasses.fields(cls)[i].type`` directly; a module with
    ``from __future__ import annotations`` leaves those as strings, which the loader
    cannot use. Idempotent.
    """
    hints = typing.get_type_hints(cls)
    for item in dataclasses.fields(cls):
        if isinstance(item.type, str):
            item.type = hints[item.name]
        if dataclasses.is_dataclass(item.type):
            resolve_string_annotations(item.type)


_YAML_TAG = "tag:yaml.org,2002:"


def node_kind(node) -> str:
    """What a YAML node holds, in words, for an error message."""
    import yaml

    if isinstance(node, yaml.MappingNode):
        return "a mapping"
    if isinstance(node, yaml.SequenceNode):
        return "a list"
    if node.tag == _YAML_TAG + "null":
        return "null"
    return repr(node.value)


def _is_schema(kind) -> bool:
    """A dataclass, or one of Drake's config structs (which list ``__fields__``)."""
    return dataclasses.is_dataclass(kind) or (isinstance(kind, type)
                                              and hasattr(kind, "__fields__"))


def _schema_fields(kind):
    return dataclasses.fields(kind) if dataclasses.is_dataclass(kind) else kind.__fields__


def _type_name(kind) -> str:
    if _is_schema(kind):
        return f"a mapping of {kind.__name__} fields"
    if typing.get_origin(kind) is list:
        return f"a list of {_type_name(typing.get_args(kind)[0])}s"
    return {float: "number", int: "integer", bool: "boolean (true or false)",
            str: "string"}.get(kind, getattr(kind, "__name__", str(kind)))


def _at(where: str, node) -> str:
    """``where`` with the node's line, unless ``where`` is a flag (one line of text)."""
    if where.startswith("--") or node is None:
        return where
    return f"{where} line {node.start_mark.line + 1}"


def check_node(node, kind, path: str, where: str) -> None:
    """Raises ConfigError unless the YAML ``node`` can load as the field type ``kind``.

    ``path`` is the dotted field path, ``where`` the source (a file, or a flag) for
    the message; the node's line is added when the source is a file.
    """
    import yaml

    def refuse(expected: str):
        raise ConfigError(f"{_at(where, node)}: {path or 'the scenario'} must be {expected}, "
                          f"got {node_kind(node)}")

    if _is_schema(kind):
        if not isinstance(node, yaml.MappingNode):
            refuse(_type_name(kind))
        fields = {item.name: item.type for item in _schema_fields(kind)}
        for key_node, value_node in node.value:
            key = key_node.value
            if key == "<<":  # a YAML merge key: its mapping(s) hold fields of this schema
                merged = value_node.value if isinstance(value_node, yaml.SequenceNode) \
                    else [value_node]
                for item in merged:
                    check_node(item, kind, path, where)
                continue
            if key in getattr(kind, "YAML_CUSTOM_KEYS", {}):
                kind.YAML_CUSTOM_KEYS[key](value_node, f"{path}.{key}" if path else key, where,
                                           check_node)
                continue
            if key not in fields:
                name = f"{path}.{key}" if path else key
                raise ConfigError(f"{_at(where, key_node)}: unknown field {name} (not in "
                                  f"{kind.__name__}); known: {sorted(fields)}")
            check_node(value_node, fields[key], f"{path}.{key}" if path else key, where)
        return
    if typing.get_origin(kind) is list:
        if not isinstance(node, yaml.SequenceNode):
            refuse(_type_name(kind))
        (item_kind,) = typing.get_args(kind)
        for index, item in enumerate(node.value):
            check_node(item, item_kind, f"{path}[{index}]", where)
        return
    if not isinstance(node, yaml.ScalarNode) or node.tag == _YAML_TAG + "null":
        refuse(f"a {_type_name(kind)}")
    tag = node.tag[len(_YAML_TAG):] if node.tag.startswith(_YAML_TAG) else node.tag
    if kind is bool:
        if tag != "bool":
            refuse(f"a {_type_name(kind)}")
    elif kind is int:
        if tag != "int":
            refuse(f"an {_type_name(kind)}")
    elif kind is str:
        if tag != "str":
            refuse(f"a {_type_name(kind)} (quote it)")
    elif kind is float and tag not in ("int", "float"):
        try:  # PyYAML reads 1e-3 as a string; Drake's loader reads it as a number
            float(node.value)
        except ValueError:
            refuse(f"a {_type_name(kind)}")
        if tag != "str":
            refuse(f"a {_type_name(kind)}")


MAX_YAML_NODES = 100_000
"""The most YAML nodes a scenario may hold once its aliases and merge keys are expanded
(the shipped scenarios hold under 1000): a few hundred bytes of nested aliases (a
"billion laughs" document) expand past any memory, so a larger one is refused before it
is walked or loaded."""
MAX_YAML_DEPTH = 64
"""The deepest nesting of mappings and lists a scenario may have (the schema nests
under 10 levels)."""
MAX_SCENARIO_FILE_BYTES = 1 << 20
"""The largest scenario file read, in bytes (1 MiB; the shipped ones are under 10 kB)."""
_CORE_TAGS = frozenset(_YAML_TAG + name for name in (
    "str", "int", "float", "bool", "null", "map", "seq", "merge", "timestamp"))
"""The tags of plain YAML values; any other (``!!python/object``, a local ``!tag``)
is refused."""


def _bounded_loader():
    """A SafeLoader whose composer refuses nesting deeper than :data:`MAX_YAML_DEPTH`
    (PyYAML's composer recurses per level: 3000 nested brackets end in a RecursionError)."""
    import yaml

    class BoundedLoader(yaml.SafeLoader):
        def compose_node(self, parent, index):
            depth = getattr(self, "_depth", 0)
            if depth >= MAX_YAML_DEPTH:
                mark = self.peek_event().start_mark
                raise yaml.YAMLError(f"nesting deeper than {MAX_YAML_DEPTH} levels at line "
                                     f"{mark.line + 1}")
            self._depth = depth + 1
            try:
                return super().compose_node(parent, index)
            finally:
                self._depth = depth

    return BoundedLoader


def check_yaml_tree(root, where: str) -> None:
    """Raises ConfigError naming ``where`` and the line when the composed YAML tree ``root``
    has a duplicate key in a mapping, a tag other than a plain value's, or more than
    :data:`MAX_YAML_NODES` nodes once aliases and merge keys are expanded.

    Each distinct node is visited once (an alias shares its anchor's node), so the walk is
    linear in the text even when the expansion is exponential.
    """
    import yaml

    expanded: dict[int, int] = {}
    entered: set[int] = set()
    stack = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        if id(node) in expanded:
            continue
        if not children_done and id(node) in entered:
            raise ConfigError(f"{_at(where, node)}: the YAML refers to itself through an "
                              "alias (a recursive structure); refused")
        entered.add(id(node))
        children = [] if isinstance(node, yaml.ScalarNode) else (
            [item for pair in node.value for item in pair]
            if isinstance(node, yaml.MappingNode) else list(node.value))
        if not children_done:
            if node.tag not in _CORE_TAGS:
                tag = node.tag.replace(_YAML_TAG, "!!", 1)
                raise ConfigError(f"{_at(where, node)}: tag {tag!r} is not allowed "
                                  "(plain YAML values only)")
            if isinstance(node, yaml.MappingNode):
                first_line: dict = {}
                for key_node, _ in node.value:
                    if not isinstance(key_node, yaml.ScalarNode) or key_node.value == "<<":
                        continue
                    if key_node.value in first_line:
                        raise ConfigError(
                            f"{_at(where, key_node)}: duplicate key {key_node.value!r} (first "
                            f"at line {first_line[key_node.value]}); give each key once")
                    first_line[key_node.value] = key_node.start_mark.line + 1
            stack.append((node, True))
            stack.extend((child, False) for child in children if id(child) not in expanded)
            continue
        expanded[id(node)] = 1 + sum(expanded.get(id(child), 0) for child in children)
        if expanded[id(node)] > MAX_YAML_NODES:
            raise ConfigError(f"{_at(where, node)}: the YAML expands to more than "
                              f"{MAX_YAML_NODES} values through its aliases and merge keys "
                              "(refused: a document this large is no scenario)")


def compose_yaml(text: str, where: str):
    """The YAML node tree of ``text``, checked by :func:`check_yaml_tree`; a syntax error
    or a nesting deeper than :data:`MAX_YAML_DEPTH` becomes a ConfigError naming
    ``where`` and the line."""
    import yaml

    try:
        root = yaml.compose(text, Loader=_bounded_loader())
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        line = f" line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(error, "problem", None) or str(error)
        raise ConfigError(f"{where}{line}: invalid YAML: {problem}") from None
    if root is not None:
        check_yaml_tree(root, where)
    return root


def read_scenario_file(filename) -> str:
    """The text of a scenario file; a missing file, a folder, anything but a regular file
    (a FIFO or a device, which would block or never end), a file over
    :data:`MAX_SCENARIO_FILE_BYTES` or an OS error becomes a ConfigError naming the file.
    The kind and size are checked with ``stat`` before the file is opened."""
    import os
    import stat

    path = Path(filename)
    try:
        status = os.stat(path)
    except FileNotFoundError:
        raise ConfigError(f"scenario file {str(path)!r} does not exist") from None
    except OSError as error:
        raise ConfigError(f"scenario file {str(path)!r} cannot be read: "
                          f"{error.strerror or error}") from None
    if stat.S_ISDIR(status.st_mode):
        raise ConfigError(f"scenario file {str(path)!r} is a folder, not a YAML file")
    if not stat.S_ISREG(status.st_mode):
        raise ConfigError(f"scenario file {str(path)!r} is not a regular file (a FIFO, "
                          "socket or device); give a YAML file")
    if status.st_size > MAX_SCENARIO_FILE_BYTES:
        raise ConfigError(f"scenario file {str(path)!r} holds {status.st_size} bytes, more "
                          f"than the {MAX_SCENARIO_FILE_BYTES} a scenario may have")
    try:
        with open(path, "rb") as stream:
            data = stream.read(MAX_SCENARIO_FILE_BYTES + 1)
        if len(data) > MAX_SCENARIO_FILE_BYTES:
            raise ConfigError(f"scenario file {str(path)!r} holds more than the "
                              f"{MAX_SCENARIO_FILE_BYTES} bytes a scenario may have")
        return data.decode("utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"scenario file {str(path)!r} cannot be read: {error}") from None
