"""Reading YAML files into schema objects, with errors that name file, field and reason."""

from __future__ import annotations

import re
from pathlib import Path
from typing import TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from ..errors import InputError

M = TypeVar("M", bound=BaseModel)
_SURROGATE = re.compile("[\ud800-\udbff][\udc00-\udfff]|[\ud800-\udfff]")  # a pair first


def _surrogate_problem(found: str) -> str:
    escapes = "".join(f"\\u{ord(c):04x}" for c in found)
    if len(found) == 2:  # JSON's way to write a character beyond U+FFFF; PyYAML does not join the two
        code = 0x10000 + ((ord(found[0]) - 0xD800) << 10) + (ord(found[1]) - 0xDC00)
        return f"the escapes {escapes} are a UTF-16 surrogate pair, which PyYAML does not join: write \\U{code:08x}"
    return (
        f"the escape {escapes} is half of a UTF-16 surrogate pair, not a character "
        "(write the character itself, or \\U and its eight hex digits)"
    )


class _Checks:
    """PyYAML's safe construction that also rejects duplicate keys (the YAML spec forbids them; PyYAML
    silently keeps the last one) and turns a scalar it cannot construct (a 5000-digit integer,
    the date 2001-13-45, ``!!bool maybe``) into a marked YAML error instead of a bare exception."""

    def construct_object(self, node, deep=False):
        try:
            value = super().construct_object(node, deep=deep)
        except yaml.YAMLError:
            raise
        except RecursionError:
            raise
        except Exception as exc:  # any other constructor failure is bad input too
            text = "not a valid value" if isinstance(exc, KeyError) else str(exc)
            if "integer string conversion" in text:
                text = "an integer with too many digits"
            elif node.tag == "tag:yaml.org,2002:timestamp" and isinstance(exc, AttributeError):
                text = "not a date (2026-12-24) or a timestamp (2026-12-24 13:30:00)"  # PyYAML's regex found none
            raw = node.value if isinstance(node.value, str) else ""
            shown = f" {raw[:40]!r}{'...' if len(raw) > 40 else ''}" if raw else ""
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read {node.tag.rsplit(':', 1)[-1]}{shown}: {text}", node.start_mark
            ) from None
        if isinstance(value, str) and (surrogate := _SURROGATE.search(value)):
            # an escape such as "\ud800" in a double-quoted string: no character, and no UTF-8 for the
            # store, the terminal or the report to write (each raised UnicodeEncodeError at its first write)
            raise yaml.constructor.ConstructorError(None, None, _surrogate_problem(surrogate.group()), node.start_mark)
        return value

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=deep)
                try:
                    duplicate = key in seen
                except TypeError:  # an unhashable key: SafeLoader reports it below
                    continue
                if duplicate:
                    raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


class _Loader(_Checks, yaml.SafeLoader):
    """The safe loader with :class:`_Checks`, on PyYAML's pure-Python parser: the reference, and
    the one whose errors the user sees."""


# libyaml's parser (PyYAML's C extension, where it was built with it) under the same Python
# construction: 8x faster (a 12 kB vehicle file in 11 ms, not 90 ms: esp check's start-up). Used
# only for a text the pure parser reads the same way (no control characters, no non-ASCII line
# breaks or byte-order mark, no directives: the two readers differ there); anything it refuses is read
# again by the pure parser, so every error is the pure parser's, word for word.
_CLoader = type("_CLoader", (_Checks, yaml.CSafeLoader), {}) if getattr(yaml, "__with_libyaml__", False) else None
_PURE_ONLY = re.compile(  # what the pure reader alone may read (its printable set, less the BOM and NEL)
    r"[^\x09\x0A\x0D\x20-\x7E\xA0-\uD7FF\uE000-\uFEFE\uFF00-\uFFFD\U00010000-\U0010FFFF]|[\u2028\u2029]|^%", re.M
)


_FAST_DEPTH = 100  # flow collections nested deeper are read by the pure parser (libyaml recurses in C)


def _shallow(text: str) -> bool:
    """No more than :data:`_FAST_DEPTH` brackets open at once (quotes ignored: an over-estimate)."""
    depth = 0
    for bracket in re.findall(r"[\[\]{}]", text):
        depth += 1 if bracket in "[{" else -1
        if depth > _FAST_DEPTH:
            return False
    return True


def _load(text: str):
    if _CLoader is not None and not _PURE_ONLY.search(text) and _shallow(text):
        try:
            return yaml.load(text, Loader=_CLoader)
        except Exception:  # noqa: BLE001 - the pure parser reads it again and says what is wrong
            pass
    return yaml.load(text, Loader=_Loader)  # a SafeLoader: no arbitrary objects


#: The largest YAML file read (bytes). The largest sensible file, a maneuver with the 1 000 road
#: patches its schema allows, is about 50 kB, a vehicle file about 10 kB; PyYAML's pure-Python
#: loader reads about 50-100 kB/s here, so 1 MiB (20 times that room) still parses in seconds,
#: where a 20 MB file would hang for minutes. Read in a bounded way: /dev/zero or a pipe ends too.
MAX_YAML_BYTES = 1 << 20


def is_suite(data: dict) -> bool:
    """A suite has maneuvers (or, when they are missing, the other keys only a suite has)."""
    return "type" not in data and any(key in data for key in ("maneuvers", "vehicles", "variants"))


def read_yaml(path: Path) -> dict:
    """Parse a YAML file that must hold a mapping (at most :data:`MAX_YAML_BYTES`)."""
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_YAML_BYTES + 1)
        if len(raw) > MAX_YAML_BYTES:
            raise InputError(
                path,
                None,
                f"the file is larger than {MAX_YAML_BYTES // 1024} KiB, the limit on a YAML file (the largest "
                "vehicle, maneuver or suite file the schemas allow is a few tens of kB)",
            )
        text = raw.decode("utf-8")
    except FileNotFoundError:
        raise InputError(path, None, "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(path, None, f"cannot read: {exc}") from None
    try:
        data = _load(text)
    except yaml.reader.ReaderError as exc:  # a character YAML does not allow (no line/column mark)
        line = text.count("\n", 0, exc.position) + 1
        column = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
        char = f"#x{exc.character:04x}" if isinstance(exc.character, int) else repr(exc.character)
        raise InputError(
            path, None, f"not valid YAML at line {line}, column {column}: unacceptable character {char}: {exc.reason}"
        ) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise InputError(path, None, f"not valid YAML{where}: {problem}") from None
    except RecursionError:
        raise InputError(path, None, "not valid YAML: nested too deeply") from None
    if not isinstance(data, dict):
        raise InputError(path, None, "the file must hold a YAML mapping (key: value lines)")
    return data


def _field_path(loc: tuple) -> str:
    parts: list[str] = []
    for item in loc:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        else:  # a key with spaces, dots or control characters (an unknown key) is quoted, on one line
            text = str(item) if re.fullmatch(r"[\w-]+", str(item)) else repr(str(item))
            parts.append(("." if parts else "") + text)
    return "".join(parts) or None


def _marks(path: Path) -> dict[tuple, tuple[int, int]]:
    """(line, column), 1-based, of every key and list item of a YAML file, by its path of keys and
    indices (the file was read once already; a file that cannot be composed gives none)."""
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_YAML_BYTES + 1)
        if len(raw) > MAX_YAML_BYTES:
            return {}
        root = yaml.compose(raw.decode("utf-8"), Loader=_Loader)
    except Exception:  # marks are a courtesy: the error itself is reported without them
        return {}
    out: dict[tuple, tuple[int, int]] = {}
    # iterative, each node once: an alias can make the node graph deep or cyclic (a fuzz find)
    stack, seen = [(root, ())], set()
    while stack:
        node, prefix = stack.pop()
        if node is None or id(node) in seen or len(prefix) > 64:
            continue
        seen.add(id(node))
        children = []
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                if isinstance(key, yaml.ScalarNode):
                    out[(*prefix, key.value)] = (key.start_mark.line + 1, key.start_mark.column + 1)
                    children.append((value, (*prefix, key.value)))
        elif isinstance(node, yaml.SequenceNode):
            for k, item in enumerate(node.value):
                out[(*prefix, k)] = (item.start_mark.line + 1, item.start_mark.column + 1)
                children.append((item, (*prefix, k)))
        stack.extend(reversed(children))  # document order: an anchor is walked before its aliases
    return out


def _fields_at(model: type[BaseModel], loc: tuple) -> list[str]:
    """The field names of the schema at ``loc`` (the mapping an unknown key was found in)."""
    import types
    import typing

    cls: object = model
    for item in loc:
        if isinstance(item, int):
            continue
        fields = getattr(cls, "model_fields", None)
        if fields is None or item not in fields:
            return []
        annotation = fields[item].annotation
        candidates = [annotation, *typing.get_args(annotation)]
        if typing.get_origin(annotation) in (types.UnionType, typing.Union, list):
            candidates += [a for arg in typing.get_args(annotation) for a in typing.get_args(arg)]
        cls = next((c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None)
    return list(getattr(cls, "model_fields", {}))


_BOUNDS = {"greater_than", "greater_than_equal", "less_than", "less_than_equal", "too_long", "too_short"}


def _field_info(model: type[BaseModel], loc: tuple):
    """The pydantic FieldInfo of the field at ``loc`` (None when the path leaves the schema)."""
    import types
    import typing

    cls: object = model
    info = None
    for item in loc:
        if isinstance(item, int):
            continue
        fields = getattr(cls, "model_fields", None)
        if fields is None or item not in fields:
            return None
        info = fields[item]
        annotation = info.annotation
        candidates = [annotation, *typing.get_args(annotation)]
        if typing.get_origin(annotation) in (types.UnionType, typing.Union, list):
            candidates += [a for arg in typing.get_args(annotation) for a in typing.get_args(arg)]
        cls = next((c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None)
    return info


def _bound_note(model: type[BaseModel], loc: tuple, error_type: str) -> str:
    """A bound's unit and why it is there (``base.limit``), for a value beyond it; empty if neither."""
    if error_type not in _BOUNDS:
        return ""
    info = _field_info(model, loc)
    if info is None:
        return ""
    import typing

    from pydantic.fields import FieldInfo

    # an optional quantity (``Q(...) | None``) keeps its Field inside the union's Annotated member
    infos = [info] + [
        meta
        for arg in typing.get_args(info.annotation)
        for meta in getattr(arg, "__metadata__", ())
        if isinstance(meta, FieldInfo)
    ]
    description = next((i.description for i in infos if i.description), "") or ""
    extras = [i.json_schema_extra for i in infos if isinstance(i.json_schema_extra, dict)]
    why = next((e["limit"] for e in extras if e.get("limit")), None)
    note = ""
    if description.startswith("SI unit: ") and not error_type.startswith("too"):
        unit = description.removeprefix("SI unit: ")
        note += "" if unit == "1" else f" {unit}"
    return note + (f" ({why})" if why else "")


def validate(model: type[M], data: dict, path: Path) -> M:
    """Validate ``data`` against ``model``; every error becomes a line of one :class:`InputError`:
    the field, the reason, a "did you mean" for an unknown key, and the line and column in the file."""
    import difflib

    try:
        return model.model_validate(data, context={"file": path})
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        marks = _marks(Path(path))
        found: list[tuple[str | None, str]] = []
        for error in errors:
            loc = tuple(x for x in error["loc"] if not (isinstance(x, str) and x.startswith("function-")))
            reason = str(error["msg"]).removeprefix("Value error, ") + _bound_note(model, loc, error["type"])
            if error["type"] == "extra_forbidden":
                reason = "unknown key"
                close = difflib.get_close_matches(str(loc[-1]), _fields_at(model, loc[:-1]), n=1) if loc else []
                if close:
                    reason += f"; did you mean {close[0]!r}?"
            elif error["type"] == "missing":
                reason = "missing required field"
            # where: the entry itself, else the nearest enclosing entry the file has (a missing field)
            where = next((marks[loc[:k]] for k in range(len(loc), 0, -1) if loc[:k] in marks), None)
            if where is not None:
                reason += f" (line {where[0]}, column {where[1]})"
            if (_field_path(loc), reason) not in found:
                found.append((_field_path(loc), reason))
        (field, reason), *more = found
        raise InputError(path, field, reason, tuple(more)) from None
