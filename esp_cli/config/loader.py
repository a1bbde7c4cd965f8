"""Reading YAML files into schema objects, with errors that name file, field and reason."""

from __future__ import annotations

import re
from pathlib import Path
from typing import TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from ..errors import InputError

M = TypeVar("M", bound=BaseModel)


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader that also rejects duplicate keys (the YAML spec forbids them; PyYAML
    silently keeps the last one) and turns a scalar it cannot construct (a 5000-digit integer,
    the date 2001-13-45, ``!!bool maybe``) into a marked YAML error instead of a bare exception."""

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep=deep)
        except yaml.YAMLError:
            raise
        except RecursionError:
            raise
        except Exception as exc:  # any other constructor failure is bad input too
            text = "not a valid value" if isinstance(exc, KeyError) else str(exc)
            if "integer string conversion" in text:
                text = "an integer with too many digits"
            value = node.value if isinstance(node.value, str) else ""
            shown = f" {value[:40]!r}{'...' if len(value) > 40 else ''}" if value else ""
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read {node.tag.rsplit(':', 1)[-1]}{shown}: {text}", node.start_mark
            ) from None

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


def read_yaml(path: Path) -> dict:
    """Parse a YAML file that must hold a mapping."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(path, None, "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(path, None, f"cannot read: {exc}") from None
    try:
        data = yaml.load(text, Loader=_Loader)  # a SafeLoader: no arbitrary objects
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


def validate(model: type[M], data: dict, path: Path) -> M:
    """Validate ``data`` against ``model``; the first error becomes an :class:`InputError`."""
    try:
        return model.model_validate(data, context={"file": path})
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        first = errors[0]
        loc = tuple(x for x in first["loc"] if not (isinstance(x, str) and x.startswith("function-")))
        reason = first["msg"]
        if first["type"] == "extra_forbidden":
            reason = "unknown key"
        elif first["type"] == "missing":
            reason = "missing required field"
        reason = reason.removeprefix("Value error, ")
        more = f" (and {len(errors) - 1} more error(s))" if len(errors) > 1 else ""
        raise InputError(path, _field_path(loc), reason + more) from None
