"""ROS messages as YAML, in the layout `ros2 topic echo` prints.

rosidl_runtime_py is not among the wheels the project installs, so the conversion walks the
generated classes' ``get_fields_and_field_types()`` itself.  Unlike the real
tool, an array longer than the truncation length is replaced by a one-line
summary (as ``--no-arr`` does) instead of being cut after N elements: a
10 MB cloud's ``data`` is never worth printing element by element.
"""
import array
import importlib
import re
import sys

import yaml

DEFAULT_TRUNCATE_LENGTH = 128

_SEQUENCE = re.compile(r'^sequence<(?P<item>[^,>]+)(?:,\s*(?P<bound>\d+))?>$')
_ARRAY = re.compile(r'^(?P<item>.+)\[(?P<size>\d+)\]$')


def _readable_type_name(item_type):
    """'pkg/Name' -> 'pkg/msg/Name', 'string<5>' -> 'string', as ros2cli names them."""
    if '/' in item_type:
        package, name = item_type.split('/', 1)
        return f'{package}/msg/{name}'
    if item_type.startswith('string<'):
        return 'string'
    if item_type.startswith('wstring<'):
        return 'wstring'
    return item_type


def summarise_array(value, field_type):
    """One-line description of an array field, e.g. '<sequence type: uint8, length: 12>'."""
    match = _SEQUENCE.match(field_type)
    if match:
        item = _readable_type_name(match.group('item').strip())
        if match.group('bound'):
            item = f"{item}[{match.group('bound')}]"
        return f'<sequence type: {item}, length: {len(value)}>'
    match = _ARRAY.match(field_type)
    if match:
        item = _readable_type_name(match.group('item').strip())
        return f"<array type: {item}[{match.group('size')}]>"
    return f'<sequence type: unknown, length: {len(value)}>'


def _is_message(value):
    return hasattr(type(value), 'get_fields_and_field_types')


def _is_array(value):
    if isinstance(value, (list, tuple, array.array)):
        return True
    # numpy arrays (fixed-size numeric fields) without importing numpy here.
    return hasattr(value, 'tolist') and hasattr(value, 'shape')


def _text(value, limit):
    if limit is not None and len(value) > limit:
        return value[:limit] + '...'
    return value


def to_plain(value, field_type=None, *, truncate_length=DEFAULT_TRUNCATE_LENGTH,
             no_arr=False, no_str=False):
    """Convert a message (or one field's value) to dicts, lists and scalars."""
    if _is_message(value):
        fields = type(value).get_fields_and_field_types()
        return {
            name: to_plain(getattr(value, name), kind, truncate_length=truncate_length,
                           no_arr=no_arr, no_str=no_str)
            for name, kind in fields.items()
        }
    if isinstance(value, bytes):
        # A `byte` field (or byte[] item): shown as characters, like ros2cli.
        return _text(''.join(chr(b) for b in value), truncate_length)
    if isinstance(value, str):
        if no_str:
            return f'<string length: <{len(value)}>>'
        return _text(value, truncate_length)
    if _is_array(value):
        too_long = truncate_length is not None and len(value) > truncate_length
        if field_type is not None and (no_arr or too_long):
            return summarise_array(value, field_type)
        items = value.tolist() if hasattr(value, 'tolist') else list(value)
        if too_long:  # no field type to summarise with: cut it short instead
            return [to_plain(v, truncate_length=truncate_length, no_str=no_str)
                    for v in items[:truncate_length]] + ['...']
        return [to_plain(v, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)
                for v in items]
    if hasattr(value, 'item') and not isinstance(value, (bool, int, float)):
        return value.item()  # numpy scalar
    return value


class _Dumper(yaml.SafeDumper):
    """Block-style YAML keeping the field order of the .msg file."""


def _represent_str(dumper, data):
    return dumper.represent_scalar('tag:yaml.org,2002:str', data)


_Dumper.add_representer(str, _represent_str)


def dump_yaml(plain):
    return yaml.dump(plain, Dumper=_Dumper, sort_keys=False, allow_unicode=True,
                     width=sys.maxsize, default_flow_style=False)


def message_to_yaml(msg, *, truncate_length=DEFAULT_TRUNCATE_LENGTH, no_arr=False,
                    no_str=False):
    """The YAML text for one message, ending in a newline."""
    return dump_yaml(to_plain(msg, truncate_length=truncate_length, no_arr=no_arr,
                              no_str=no_str))


def _field_value(current, field_type, value):
    """`value` (from YAML) converted to what the field `field_type` holds now."""
    if _is_message(current):
        if not isinstance(value, dict):
            raise TypeError(f"expected a mapping for a '{type(current).__name__}' field, "
                            f'got {value!r}')
        set_message_fields(current, value)
        return current
    if _is_array(current) and isinstance(value, list):
        match = _SEQUENCE.match(field_type) or _ARRAY.match(field_type)
        item_type = match.group('item').strip() if match else ''
        if '/' in item_type:  # a sequence of messages: build each item from its mapping
            package, name = item_type.split('/', 1)
            item_class = getattr(importlib.import_module(f'{package}.msg'), name)
            items = []
            for entry in value:
                item = item_class()
                set_message_fields(item, entry)
                items.append(item)
            return items
        return value
    if isinstance(current, bool) or isinstance(current, str) or isinstance(current, bytes):
        return type(current)(value) if not isinstance(current, bytes) else bytes([value])
    if isinstance(current, float):
        return float(value)
    if isinstance(current, int):
        return int(value)
    return value


def set_message_fields(msg, values):
    """Fill `msg` from a mapping, as rosidl_runtime_py.set_message_fields does.

    Unknown field names are an error (a typo must not go unnoticed); nested
    messages take nested mappings, sequences of messages lists of mappings.
    """
    if values is None:
        return msg
    if not isinstance(values, dict):
        raise TypeError(f'expected a mapping of field names to values, got {values!r}')
    fields = type(msg).get_fields_and_field_types()
    for name, value in values.items():
        if name not in fields:
            raise AttributeError(f"'{type(msg).__name__}' has no field '{name}'")
        setattr(msg, name, _field_value(getattr(msg, name), fields[name], value))
    return msg
