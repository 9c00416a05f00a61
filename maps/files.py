"""Reading a map's text file, with the one error a user sees when it cannot be read; YAML without aliases; values
quoted short in errors."""

from __future__ import annotations

import yaml

from wheelplan.maps.errors import MapFormatError

#: characters of a value an error message quotes at the most
QUOTE_CHARS = 80


def read_text(path: str) -> str:
    """The file's text (UTF-8), or MapFormatError naming the file."""
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except OSError as e:
        raise MapFormatError(f"{path}: cannot read ({e.strerror})") from None
    except UnicodeDecodeError:
        raise MapFormatError(f"{path}: not a text file") from None


def quoted(value: object, limit: int = QUOTE_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters, for an error message: a value from a file or a request may be
    as large as the file, and an error must not grow with it.  A container is described, not expanded."""
    if isinstance(value, (list, tuple, dict, set)) and not (
            len(value) <= 8 and all(isinstance(v, (int, float, str, bool, type(None))) for v in value)):
        kind = "a mapping" if isinstance(value, dict) else "a set" if isinstance(value, set) else "a list"
        text = f"{kind} of {len(value)}"  # never its repr, which may be as large as the file
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class _NoAliases(yaml.SafeLoader):
    """PyYAML's safe loader refusing aliases: ten nested aliases in a few hundred bytes expand to gigabytes
    (the 'billion laughs'); no map or robot file needs one."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(None, None, f"aliases (*{event.anchor}) are not accepted",
                                              event.start_mark)
        return super().compose_node(parent, index)


def load_yaml(text: str):
    """``text`` as YAML's safe loader reads it, refusing aliases (yaml.YAMLError, as the loader's own errors)."""
    return yaml.load(text, Loader=_NoAliases)  # noqa: S506 (a SafeLoader)
