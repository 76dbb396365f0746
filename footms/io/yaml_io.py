"""The one YAML reader of footms: safe, and strict about duplicate keys.

YAML lets a mapping give a key twice and keeps the last value silently; in a
landmark file or a subject.yaml that is a wrong number nobody sees. Every
YAML file footms reads (subject.yaml, landmarks, pipeline and study configs,
C3D mappings, setups, actuators, templates) goes through :func:`read_yaml` /
:func:`load_yaml_text`, which refuse a duplicate key naming the file, the
line and the key, and turn every other YAML problem into a
:class:`~footms.io.errors.FootmsInputError` naming the file.

Merge keys (``<<: *anchor``) keep their meaning: a key given explicitly next
to a merge overrides the merged one, as YAML says.
"""
from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Any

import yaml

from footms.io.errors import FootmsInputError

__all__ = ["DuplicateKeyError", "load_yaml_text", "read_yaml", "strict_loader"]


class DuplicateKeyError(Exception):
    """A mapping gives one key twice (``key``, 1-based ``line`` and ``first_line``)."""

    def __init__(self, key, line: int, first_line: int):
        self.key, self.line, self.first_line = key, line, first_line
        super().__init__(f"key {key!r} given twice (lines {first_line} and {line})")


@functools.cache
def strict_loader() -> type:
    """``yaml.SafeLoader`` that refuses a key given twice in one mapping (:class:`DuplicateKeyError`).

    Built at first use, so that importing this module does not import PyYAML (a command that
    reads no YAML file, such as ``footms id -s setup.xml``, does not pay for it).
    """
    class StrictLoader(yaml.SafeLoader):
        """``yaml.SafeLoader`` that refuses a key given twice in one mapping."""

        def construct_mapping(self, node, deep=False):
            """The mapping of ``node``; a key given twice raises :class:`DuplicateKeyError`."""
            if isinstance(node, yaml.MappingNode):
                seen: dict[Any, int] = {}
                for key_node, _ in node.value:
                    if key_node.tag == "tag:yaml.org,2002:merge":
                        continue
                    key = self.construct_object(key_node, deep=True)
                    try:
                        first = seen.get(key)
                    except TypeError:  # an unhashable key: SafeLoader reports it
                        continue
                    line = key_node.start_mark.line + 1
                    if first is not None:
                        raise DuplicateKeyError(key, line, first)
                    seen[key] = line
            return super().construct_mapping(node, deep)

    return StrictLoader


def load_yaml_text(text: str, source: object = "YAML") -> Any:
    """Parse YAML text strictly (see the module doc); ``source`` names the file in messages.

    Raises
    ------
    FootmsInputError
        A duplicate key (file, line and key) or any YAML syntax error.
    """
    try:
        return yaml.load(text, Loader=strict_loader())  # noqa: S506 - a SafeLoader
    except DuplicateKeyError as exc:
        raise FootmsInputError(
            f"{source}:{exc.line}: key {exc.key!r} is given twice in one mapping (also at line "
            f"{exc.first_line}); YAML would silently keep the last one. Fix: keep one of them."
        ) from None
    except yaml.YAMLError as exc:
        raise FootmsInputError(f"{source}: not valid YAML ({exc}). Fix: correct the syntax.") from None
    except RecursionError:
        raise FootmsInputError(f"{source}: not valid YAML (nested too deeply). Fix: correct the file.") from None


def read_yaml(path: str | os.PathLike[str], what: str = "YAML file") -> Any:
    """Read and parse a YAML file strictly (:func:`load_yaml_text`).

    Raises
    ------
    FootmsInputError
        The file is missing, unreadable, not UTF-8 text, or not valid YAML.
    """
    p = Path(path)
    if not p.is_file():
        raise FootmsInputError(f"{p}: {what} not found. Fix: check the path.")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise FootmsInputError(f"{p}: {what} is not UTF-8 text ({exc.reason} at byte {exc.start}). "
                               "Fix: save it as UTF-8 text.") from None
    except OSError as exc:
        raise FootmsInputError(f"{p}: cannot read the {what} ({exc.strerror or exc}). "
                               "Fix: check the file's permissions.") from None
    return load_yaml_text(text, p)
