"""Dotted keys into nested scenario mappings: ``controller.kp``, ``initial.offset.0`` (a list entry by index)."""

import copy

__all__ = ["get_key", "set_key", "remove_key", "blocking_value"]


def _parts(key):
    return [int(p) if p.isdigit() else p for p in key.split(".")]


def get_key(data, key):
    """The value at dotted ``key`` in a nested mapping (list entries by index); KeyError when absent."""
    node = data
    for part in _parts(key):
        if isinstance(part, int) and isinstance(node, list) and part < len(node):
            node = node[part]
        elif isinstance(part, str) and isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise KeyError(key)
    return node


def set_key(data, key, value, defaults=None):
    """Set dotted ``key`` in the nested mapping ``data`` (made as needed); a list absent from ``data`` is
    copied from ``defaults`` (the validated scenario) before one entry is set.

    Raises
    ------
    KeyError
        A path through something that is neither a mapping nor a list, or a list index out of range.
    """
    parts = _parts(key)
    node, path = data, []
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        path.append(str(part))
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise KeyError(key)
            if last:
                node[part] = value
                return
            node = node[part]
            continue
        if not isinstance(node, dict):
            raise KeyError(key)
        if last:
            node[part] = value
            return
        if part not in node or node[part] is None:
            following = parts[i + 1]
            if isinstance(following, int):
                try:
                    node[part] = copy.deepcopy(list(get_key(defaults or {}, ".".join(path))))
                except (KeyError, TypeError):
                    raise KeyError(key) from None
            else:
                node[part] = {}
        node = node[part]


def blocking_value(data, key):
    """The value a dotted key cannot pass through (for the message)."""
    node = data
    for part in _parts(key):
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
        else:
            return node
    return node


def remove_key(data, key):
    """Remove dotted ``key`` from a nested mapping if it is there (nothing to remove is not an error)."""
    *head, last = key.split(".")
    try:
        node = get_key(data, ".".join(head)) if head else data
    except KeyError:
        return
    if isinstance(node, dict):
        node.pop(last, None)


class ChangeError(KeyError):
    """A dotted key of a change that is no path into the mapping; ``key`` names it."""

    def __init__(self, key):
        super().__init__(key)
        self.key = key


def apply_changes(data, changes, defaults=None):
    """Set dotted keys in a nested mapping (in place), the way a study's ``set:`` and a scenario's changes do.

    A value of ``None`` removes the key (back to its default). A new ``type`` of a section
    (``controller.type``, ``trajectory.type``) starts that section afresh: the old type's keys go,
    the other changes give the new type's.

    Parameters
    ----------
    data : dict
        The mapping as written (changed in place and returned).
    changes : dict
        Dotted key -> value.
    defaults : dict, optional
        The validated mapping, for lists absent from ``data`` (see :func:`set_key`).

    Raises
    ------
    ChangeError
        A key that passes through a value that is neither a mapping nor a list.
    """
    for key, value in changes.items():
        if key.endswith(".type") and value is not None:
            try:
                current = get_key(data, key)
            except KeyError:
                current = None
            if current != value:
                try:
                    set_key(data, key[:-len(".type")], {"type": value}, defaults)
                except KeyError:
                    raise ChangeError(key) from None
    for key, value in changes.items():
        try:
            if value is None:
                remove_key(data, key)
            else:
                set_key(data, key, copy.deepcopy(value), defaults)
        except ChangeError:
            raise
        except KeyError:
            raise ChangeError(key) from None
    return data

