"""Task, contact and constraint configurations in YAML, through Drake's ``yaml_load_typed``
and ``yaml_dump_typed``.

The configurations are frozen dataclasses that check their fields when made, so Drake's
loader cannot default-construct one and fill it in place. Each has a *schema* instead, a
plain dataclass of the same fields in Drake's YAML types (lists for tuples), made from
the configuration's type hints and named as its class (:func:`yaml_schema`)::

    text = yaml_dump_typed(to_schema(config))
    again = from_schema(yaml_load_typed(schema=yaml_schema(type(config)), data=text))

:func:`dump_config` and :func:`load_config` do those two lines. A YAML task set is a
list of tagged configurations (``entries: [!ComTaskConfig {...}, ...]``;
:func:`dump_taskset`, :func:`load_taskset`; ``read_taskset`` reads ``.yaml`` files with
it). Loading checks the values as the XML reader does and refuses unknown keys.
docs/drake_users.md ("Configs and task sets in YAML") has the rest.
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing

from ocra_drake.exceptions import ConfigError, InvalidInputError

#: Fields of every configuration that say where it was read, not what it is.
_LOCATION_FIELDS = ("source", "lines")


def _is_union(hint) -> bool:
    return typing.get_origin(hint) in (typing.Union, types.UnionType)


def _schema_type(hint):
    """Drake's YAML type for a configuration field's type hint."""
    origin = typing.get_origin(hint)
    if _is_union(hint):
        args = tuple(_schema_type(a) for a in typing.get_args(hint))
        return typing.Union[args]  # noqa: UP007 (a runtime Union, for Drake)
    if origin is tuple:
        args = [a for a in typing.get_args(hint) if a is not Ellipsis]
        item = _schema_type(args[0]) if args else float
        return list[item]
    if dataclasses.is_dataclass(hint):
        return yaml_schema(hint)
    return hint


def _default(field: dataclasses.Field, hint):
    """The schema field's default: the configuration's, as YAML values."""
    if field.default is not dataclasses.MISSING:
        value = _to_yaml(field.default)
    elif field.default_factory is not dataclasses.MISSING:
        value = _to_yaml(field.default_factory())
    else:  # required: an empty value the configuration's check refuses if left so
        value = {str: "", float: 0.0, int: 0, bool: False}.get(hint)
    if isinstance(value, list | dict) or dataclasses.is_dataclass(value):
        return dataclasses.field(default_factory=functools.partial(_copy, value))
    return dataclasses.field(default=value)


def _copy(value):
    import copy

    return copy.deepcopy(value)


@functools.cache
def yaml_schema(config_type: type) -> type:
    """The YAML schema of a configuration type: a plain dataclass of its fields (not the
    file location) with Drake's YAML types, named as the type (Drake's tag of it).

    Raises:
        InvalidInputError: for a type that is not a dataclass.
    """
    if not dataclasses.is_dataclass(config_type):
        raise InvalidInputError(f"config_type={config_type!r}: expected a dataclass")
    hints = typing.get_type_hints(config_type)
    fields = []
    for field in dataclasses.fields(config_type):
        if field.name in _LOCATION_FIELDS or not field.init:
            continue
        hint = _schema_type(hints[field.name])
        fields.append((field.name, hint, _default(field, hints[field.name])))
    schema = dataclasses.make_dataclass(config_type.__name__, fields)
    schema.__module__ = __name__
    schema.__doc__ = f"The YAML schema of {config_type.__module__}.{config_type.__qualname__}."
    schema._config_type = config_type
    return schema


def _to_yaml(value):
    if isinstance(value, tuple | list):
        return [_to_yaml(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_schema(value)
    return value


def to_schema(config):
    """The schema instance of a configuration (its YAML fields), for ``yaml_dump_typed``."""
    schema = yaml_schema(type(config))
    return schema(**{f.name: _to_yaml(getattr(config, f.name)) for f in dataclasses.fields(schema)})


def _from_yaml(value, hint):
    if value is None:
        return None
    if _is_union(hint):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        sequences = [a for a in args if typing.get_origin(a) is tuple]
        if isinstance(value, list) and sequences:
            return _from_yaml(value, sequences[0])
        scalars = [a for a in args if typing.get_origin(a) is not tuple]
        return _from_yaml(value, scalars[0]) if scalars else value
    if typing.get_origin(hint) is tuple:
        args = [a for a in typing.get_args(hint) if a is not Ellipsis]
        item = args[0] if args else float
        return tuple(_from_yaml(v, item) for v in value)
    if dataclasses.is_dataclass(hint):
        return from_schema(value)
    return value


def from_schema(instance):
    """The configuration of a schema instance (checked as when made in Python).

    Raises:
        ConfigError: for a bad value (naming the field).
    """
    config_type = type(instance)._config_type
    hints = typing.get_type_hints(config_type)
    values = {
        f.name: _from_yaml(getattr(instance, f.name), hints[f.name])
        for f in dataclasses.fields(instance)
    }
    return config_type(**values)


def dump_config(config) -> str:
    """A configuration as YAML (``yaml_dump_typed``; fields at their defaults omitted)."""
    from pydrake.common.yaml import yaml_dump_typed

    schema = yaml_schema(type(config))
    return yaml_dump_typed(to_schema(config), defaults=schema())


def load_config(data: str, config_type: type):
    """A configuration of ``config_type`` read from YAML text (``yaml_load_typed``).

    Raises:
        ConfigError: for a bad value or an unknown key.
    """
    from pydrake.common.yaml import yaml_load_typed

    try:
        instance = yaml_load_typed(schema=yaml_schema(config_type), data=data)
    except RuntimeError as error:
        raise ConfigError(f"{config_type.__name__}: {error}") from None
    return from_schema(instance)


@functools.cache
def taskset_schema() -> type:
    """The YAML schema of a task set: ``entries``, a list of tagged configurations of the
    registered types."""
    from ocra_drake import registry

    schemas = tuple(yaml_schema(t.config) for t in registry.types())
    schema = dataclasses.make_dataclass(
        "TaskSetYaml",
        [("entries", list[typing.Union[schemas]], dataclasses.field(default_factory=list))],  # noqa: UP007
    )
    schema.__module__ = __name__
    return schema


def dump_taskset(configs) -> str:
    """Configurations (a :class:`~ocra_drake.taskset.spec.TaskSet`'s ``configs``) as a YAML
    task set."""
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(taskset_schema()(entries=[to_schema(c) for c in configs]))


def load_taskset(data: str | None = None, *, filename: str | None = None) -> list:
    """The configurations of a YAML task set (text or file), in file order.

    Raises:
        ConfigError: for a bad value, an unknown key or an unknown tag (with the file).
    """
    from pydrake.common.yaml import yaml_load_typed

    try:
        loaded = yaml_load_typed(schema=taskset_schema(), data=data, filename=filename)
    except RuntimeError as error:
        raise ConfigError(str(error), file=filename) from None
    configs = []
    for entry in loaded.entries:
        try:
            configs.append(from_schema(entry))
        except ConfigError as error:
            if filename is None or error.file is not None:
                raise
            raise ConfigError(str(error), file=filename, task=entry.name) from None
    return configs
