"""Typed configuration values: plain values (from a file, a request, a ROS parameter) structured
into the types a config class declares, with cattrs.

Supported field types: ``bool``, ``int``, ``float`` (an int is taken and becomes a float), ``str``,
``None``, ``Any``, attrs classes (from a mapping, every key a field of the class; from an instance
of the class as it is), ``list``/``Sequence``, ``tuple`` (of one type, or of fixed length),
``set``/``frozenset``, ``dict``/``Mapping``, ``Optional`` and ``Union`` (a value of exactly one
arm's type goes to that arm first, then the first arm that takes it), ``Literal``, enums (a member,
a member's value or a member's name), and numpy arrays (``np.ndarray``, ``npt.NDArray[dtype]``:
from a list, nested for more dimensions, of numbers; the dtype when one is declared). No value
is coerced from another kind: ``"3"`` is not an int, ``1`` is not a bool, ``"a"`` is not a list.
A field with an attrs converter receives the value as given, and its converter decides; a field
without an annotation, or annotated ``Any`` or ``object``, takes any value as given; a field of
another type (a ROS message, a class of the user's) takes an instance of it, nothing else.

Every refusal is one ``ConfigError`` naming each wrong value by its key path (``limits.speed``,
``waypoints[2].x``): ``limits.speed: expected float, got 'fast'``. attrs validators run as the
values are built; a validator's refusal is reported at the path of the field it guards.
"""

from __future__ import annotations

import enum
import functools
import re
import types
import typing
from collections.abc import Callable, Mapping, MutableMapping, MutableSequence, MutableSet, Sequence, Set
from typing import Any, Literal, Union, get_args, get_origin

import attrs
import cattrs
import cattrs.cols
import cattrs.gen
from cattrs.errors import ClassValidationError, ForbiddenExtraKeysError, IterableValidationError

from aiosugar._core.exceptions import ConfigError

#: the longest rendering of a refused value in a message
_SHOWN_CHARS = 80
#: the most refusals one message lists
_MAX_LISTED = 10
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _refused(errors: list[tuple[str, str]]) -> ConfigError:
    """One refusal of the (key path, reason) pairs, paths relative to the value structured."""
    return ConfigError(message(errors), errors)


def _refuse(reason: str) -> typing.NoReturn:
    raise _refused([("", reason)])


def shown(value: Any) -> str:
    """``value`` as a message quotes it (its repr, bounded)."""
    text = repr(value)
    return text if len(text) <= _SHOWN_CHARS else f"{text[:_SHOWN_CHARS]}..."


def type_name(kind: Any) -> str:
    """How a message names a field type: ``float``, ``list[Limits]``, ``float | None``."""
    if kind is type(None) or kind is None:
        return "None"
    if _is_union(kind):
        return " | ".join(type_name(arm) for arm in get_args(kind))
    if get_origin(kind) is Literal:
        return "one of " + ", ".join(shown(value) for value in get_args(kind))
    if _is_ndarray(kind):
        dtype = _declared_dtype(kind)
        return "array" if dtype is None else f"array of {dtype}"
    origin, args = get_origin(kind), get_args(kind)
    if origin is not None and args:
        return f"{getattr(origin, '__name__', str(origin))}[{', '.join(type_name(arg) for arg in args)}]"
    return getattr(kind, "__name__", str(kind))


def join(path: str, part: str | int) -> str:
    """``path`` extended by a field or key name (``a.b``) or a list index (``a[2]``)."""
    if isinstance(part, str) and _IDENTIFIER.fullmatch(part):
        return f"{path}.{part}" if path else part
    return f"{path}[{part!r}]"


def errors_of(exc: BaseException, path: str = "") -> list[tuple[str, str]]:
    """The (key path, message) refusals an exception raised while structuring holds."""
    if isinstance(exc, ConfigError):
        return [(_joined(path, sub), message) for sub, message in exc.errors]
    if isinstance(exc, ClassValidationError | IterableValidationError):
        with_notes, without = exc.group_exceptions()
        errors: list[tuple[str, str]] = []
        for sub, note in with_notes:
            part = note.name if isinstance(exc, ClassValidationError) else note.index
            errors += errors_of(sub, join(path, part))
        for sub in without:
            errors += errors_of(sub, path)
        return errors
    if isinstance(exc, ForbiddenExtraKeysError):
        known = ", ".join(field.name for field in attrs.fields(exc.cl))
        return [(join(path, key), f"no such field in {exc.cl.__name__} (its fields: {known})")
                for key in sorted(exc.extra_fields)]
    if isinstance(exc, KeyError):
        return [(path, "required, missing")]
    return [(path, reason_of(exc))]


def _joined(path: str, sub: str) -> str:
    if not sub:
        return path
    if not path or sub.startswith("["):
        return path + sub
    return f"{path}.{sub}"


def message(errors: list[tuple[str, str]]) -> str:
    """The refusals as one message: ``a.b: expected float, got 'x'; c: ...``."""
    listed = [f"{path}: {text}" if path else text for path, text in errors[:_MAX_LISTED]]
    if len(errors) > _MAX_LISTED:
        listed.append(f"and {len(errors) - _MAX_LISTED} more")
    return "; ".join(listed)


# -- the hooks: strict scalars, attrs classes from mappings, containers of the right shape ---------

def _structure_bool(value: Any, _kind: Any) -> bool:
    if not isinstance(value, bool):
        _refuse(f"expected bool, got {shown(value)}")
    return value


def _structure_int(value: Any, _kind: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        _refuse(f"expected int, got {shown(value)}")
    return int(value)


def _structure_float(value: Any, _kind: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        _refuse(f"expected float, got {shown(value)}")
    return float(value)


def _structure_str(value: Any, _kind: Any) -> str:
    if not isinstance(value, str):
        _refuse(f"expected str, got {shown(value)}")
    return value


def _structure_none(value: Any, _kind: Any) -> None:
    if value is not None:
        _refuse(f"expected None, got {shown(value)}")


def _same_value(a: Any, b: Any) -> bool:
    """Equal and of one type (``1`` is not ``True``, ``1.0`` is not ``1``)."""
    return type(a) is type(b) and a == b


def _structure_literal(value: Any, kind: Any) -> Any:
    for allowed in get_args(kind):
        if _same_value(value, allowed) or (isinstance(allowed, enum.Enum)
                                           and _enum_member(type(allowed), value) is allowed):
            return allowed
    _refuse(f"expected {type_name(kind)}, got {shown(value)}")


def _enum_member(kind: type[enum.Enum], value: Any) -> enum.Enum | None:
    if isinstance(value, kind):
        return value
    for member in kind:
        if _same_value(member.value, value):
            return member
    if isinstance(value, str) and value in kind.__members__:
        return kind.__members__[value]
    return None


def _structure_enum(value: Any, kind: type[enum.Enum]) -> enum.Enum:
    member = _enum_member(kind, value)
    if member is None:
        values = ", ".join(shown(member.value) for member in kind)
        _refuse(f"expected a {kind.__name__} ({values}, or a member's name), got {shown(value)}")
    return member


def _is_enum(kind: Any) -> bool:
    return isinstance(kind, type) and issubclass(kind, enum.Enum)


def _is_union(kind: Any) -> bool:
    return get_origin(kind) in (Union, types.UnionType)


def _is_ndarray(kind: Any) -> bool:
    origin = get_origin(kind) or kind
    return getattr(origin, "__module__", None) == "numpy" and getattr(origin, "__name__", None) == "ndarray"


def _declared_dtype(kind: Any) -> Any:
    """The dtype ``npt.NDArray[np.float64]`` declares (None for a bare ``np.ndarray``)."""
    args = get_args(kind)
    if len(args) == 2:
        dtype_args = get_args(args[1])
        if dtype_args and isinstance(dtype_args[0], type):
            return dtype_args[0].__name__
    return None


def _structure_ndarray(value: Any, kind: Any) -> Any:
    import numpy as np  # only a config with array fields needs numpy

    dtype = _declared_dtype(kind)
    if not isinstance(value, list | tuple | np.ndarray):
        _refuse(f"expected {type_name(kind)} (a list of numbers), got {shown(value)}")
    try:
        array = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError):
        _refuse(f"expected {type_name(kind)} (a list of numbers, nested lists of one length), "
                f"got {shown(value)}")
    if dtype is None and array.dtype.kind not in "biufc":
        _refuse(f"expected {type_name(kind)} (a list of numbers), got {shown(value)}")
    return array


def _shape_checked(check: Callable[[Any], bool], what: str,
                   make: Callable[[Any], Callable[[Any, Any], Any]]) -> Callable[[Any], Any]:
    """A hook factory whose hooks refuse a value that is not ``what`` before ``make``'s hook runs."""
    def factory(kind: Any) -> Callable[[Any, Any], Any]:
        inner = make(kind)

        def hook(value: Any, kind: Any) -> Any:
            if not check(value):
                _refuse(f"expected {type_name(kind)} ({what}), got {shown(value)}")
            return inner(value, kind)
        return hook
    return factory


def _is_sequence_value(value: Any) -> bool:
    return isinstance(value, list | tuple)


def _is_list_type(kind: Any) -> bool:
    return (get_origin(kind) or kind) in (list, Sequence, MutableSequence)


def _is_set_type(kind: Any) -> bool:
    return (get_origin(kind) or kind) in (set, frozenset, Set, MutableSet)


def _is_tuple_type(kind: Any) -> bool:
    return (get_origin(kind) or kind) is tuple


def _is_mapping_type(kind: Any) -> bool:
    return (get_origin(kind) or kind) in (dict, Mapping, MutableMapping)


class _Converter(cattrs.Converter):
    """cattrs with aiosugar's rules (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(forbid_extra_keys=True, prefer_attrib_converters=True, detailed_validation=True,
                         structure_fallback_factory=_instances_only)
        for kind, hook in ((bool, _structure_bool), (int, _structure_int), (float, _structure_float),
                           (str, _structure_str), (type(None), _structure_none)):
            self.register_structure_hook(kind, hook)
        self.register_structure_hook_func(_is_enum, _structure_enum)
        self.register_structure_hook_func(lambda kind: get_origin(kind) is Literal, _structure_literal)
        self.register_structure_hook_func(_is_ndarray, _structure_ndarray)
        self.register_structure_hook_factory(
            _is_list_type, _shape_checked(_is_sequence_value, "a list",
                                          lambda kind: cattrs.cols.list_structure_factory(kind, self)))
        self.register_structure_hook_factory(
            _is_set_type, _shape_checked(lambda value: isinstance(value, list | tuple | set | frozenset),
                                         "a list", lambda _kind: self._structure_items))
        self.register_structure_hook_factory(
            _is_tuple_type,
            _shape_checked(_is_sequence_value, "a list", lambda _kind: self._structure_tuple_of))
        self.register_structure_hook_factory(
            _is_mapping_type, _shape_checked(lambda value: isinstance(value, Mapping), "a mapping",
                                             self.gen_structure_mapping))
        self.register_structure_hook_factory(attrs.has, self._attrs_hook)
        self.register_structure_hook_func(_is_union, self._structure_union)
        self.register_unstructure_hook_func(_is_ndarray, lambda array: array.tolist())

    def _attrs_hook(self, cls: type) -> Callable[[Any, Any], Any]:
        build = cattrs.gen.make_dict_structure_fn(cls, self, _cattrs_forbid_extra_keys=True,
                                                  _cattrs_prefer_attrib_converters=True,
                                                  _cattrs_detailed_validation=True)

        own = get_origin(cls) or cls  # a generic attrs class's instances are of its origin

        def hook(value: Any, kind: Any) -> Any:
            if isinstance(value, own):
                return value
            if not isinstance(value, Mapping):
                _refuse(f"expected a mapping of {cls.__name__}'s fields, got {shown(value)}")
            try:
                return build(value, kind)
            except ClassValidationError as exc:
                with_notes, without = exc.group_exceptions()
                refusal = without[0] if len(without) == 1 and not with_notes else None
                if isinstance(refusal, TypeError | ValueError) and not isinstance(
                        refusal, ForbiddenExtraKeysError):  # the constructor: a converter or validator
                    raise _refused(self._attributed(cls, value, refusal)) from exc
                raise
        return hook

    def _attributed(self, cls: type, value: Mapping[str, Any], exc: BaseException) -> list[tuple[str, str]]:
        """``attributed`` for a class built from ``value``: its fields structured as ``build`` did
        (they were, or it would have raised a ``ClassValidationError``)."""
        kinds = field_types(cls)
        typed: dict[str, Any] = {}
        convert = []
        for field in attrs.fields(cls):
            if field.name not in value:
                continue
            if field.converter is not None:
                typed[field.name] = value[field.name]
                convert.append(field.name)
            else:
                try:
                    typed[field.name] = self.structure(value[field.name], kinds[field.name])
                except Exception:
                    return [("", reason_of(exc))]
        return attributed(cls, typed, exc, convert=convert)

    def _structure_items(self, value: Any, kind: Any) -> Any:
        args = get_args(kind)
        item_type = args[0] if args else Any
        items, errors = [], []
        for index, item in enumerate(value):
            try:
                items.append(self.structure(item, item_type))
            except Exception as exc:
                errors += errors_of(exc, f"[{index}]")
        if errors:
            raise _refused(errors)
        return frozenset(items) if (get_origin(kind) or kind) is frozenset else set(items)

    def _structure_tuple_of(self, value: Any, kind: Any) -> tuple[Any, ...]:
        args = get_args(kind)
        if not args:
            item_types: list[Any] = [Any] * len(value)
        elif len(args) == 2 and args[1] is Ellipsis:
            item_types = [args[0]] * len(value)
        elif len(args) != len(value):
            _refuse(f"expected {type_name(kind)} ({len(args)} items), got {shown(value)}")
        else:
            item_types = list(args)
        items, errors = [], []
        for index, (item, item_type) in enumerate(zip(value, item_types, strict=True)):
            try:
                items.append(self.structure(item, item_type))
            except Exception as exc:
                errors += errors_of(exc, f"[{index}]")
        if errors:
            raise _refused(errors)
        return tuple(items)

    def _structure_union(self, value: Any, kind: Any) -> Any:
        arms = get_args(kind)
        failed: list[tuple[Any, BaseException]] = []
        shaped = [arm for arm in arms if _fits_shape(value, arm)]
        for arm in [*shaped, *(arm for arm in arms if arm not in shaped)]:
            try:
                return self.structure(value, arm)
            except Exception as exc:
                failed.append((arm, exc))
        deeper = [exc for arm, exc in failed if arm in shaped and _is_container(arm)]
        if len(deeper) == 1:  # the one arm of the value's shape: its own refusals say more
            raise _refused(errors_of(deeper[0]))
        _refuse(f"expected {type_name(kind)}, got {shown(value)}")


def _instances_only(kind: Any) -> Callable[[Any, Any], Any]:
    """The hook of a type these rules do not build (a ROS message, a class of the user's): an
    instance passes as it is, anything else is refused."""
    def hook(value: Any, _kind: Any) -> Any:
        if isinstance(kind, type) and isinstance(value, kind):
            return value
        _refuse(f"expected {type_name(kind)} (an instance: it is not built from plain values), "
                f"got {shown(value)}")
    return hook


def _is_container(kind: Any) -> bool:
    return attrs.has(get_origin(kind) or kind) or _is_list_type(kind) or _is_tuple_type(kind) \
        or _is_set_type(kind) or _is_mapping_type(kind) or _is_ndarray(kind)


def _fits_shape(value: Any, kind: Any) -> bool:
    """Whether ``value`` is of ``kind``'s own kind (no conversion), for a union's first pass."""
    if kind is Any:
        return True
    if kind in (bool, int, float, str):
        return type(value) is kind
    if kind is type(None):
        return value is None
    if get_origin(kind) is Literal:
        return any(_same_value(value, allowed) for allowed in get_args(kind))
    if _is_enum(kind):
        return isinstance(value, kind) or any(_same_value(member.value, value) for member in kind)
    if attrs.has(get_origin(kind) or kind):
        return isinstance(value, Mapping | (get_origin(kind) or kind))
    if _is_mapping_type(kind):
        return isinstance(value, Mapping)
    if _is_list_type(kind) or _is_tuple_type(kind) or _is_set_type(kind) or _is_ndarray(kind):
        return _is_sequence_value(value) or type(value).__name__ == "ndarray"
    return False


def attributed(cls: type, values: Mapping[str, Any], exc: BaseException, *,
               convert: typing.Collection[str] = ()) -> list[tuple[str, str]]:
    """The field an error of ``cls``'s constructor (a converter or validator) belongs to, found
    by running them again one by one, in attrs' order, on ``values`` (a field not given has its
    default; those named in ``convert`` go through their field's converter first); the class
    itself when none refuses alone."""
    fields = attrs.fields(cls)
    instance = object.__new__(cls)  # not initialised: the constructor is what refused
    for field in fields:
        if field.name in values:
            value = values[field.name]
            if field.name not in convert or field.converter is None:
                object.__setattr__(instance, field.name, value)
                continue
        elif isinstance(field.default, attrs.Factory):  # type: ignore[arg-type]
            value = field.default.factory(instance) if field.default.takes_self else field.default.factory()
        elif field.default is not attrs.NOTHING:
            value = field.default
        else:
            continue
        if field.converter is not None:
            try:
                value = _convert(field, value, instance)
            except (TypeError, ValueError) as own:
                return [(field.name, reason_of(own))]
            except Exception:  # it needs what the constructor would have set: not this field's alone
                return [("", reason_of(exc))]
        object.__setattr__(instance, field.name, value)
    for field in fields:
        if field.validator is not None and hasattr(instance, field.name):
            try:
                field.validator(instance, field, getattr(instance, field.name))
            except (TypeError, ValueError) as own:
                return [(field.name, reason_of(own))]
            except Exception:  # as above
                return [("", reason_of(exc))]
    return [("", reason_of(exc))]


def reason_of(exc: BaseException) -> str:
    """An exception's message: its first argument when that is text (attrs' ``instance_of``
    raises with the attribute, the type and the value as further arguments), else ``str``."""
    if len(exc.args) > 1 and isinstance(exc.args[0], str):
        return exc.args[0]
    return str(exc) or type(exc).__name__


def _convert(field: attrs.Attribute, value: Any, instance: Any) -> Any:
    converter = field.converter
    if isinstance(converter, attrs.Converter):
        return converter(value, instance, field)  # type: ignore[call-arg]
    return converter(value)  # type: ignore[misc]


@functools.cache
def converter() -> _Converter:
    """The converter of configuration values (one per process)."""
    return _Converter()


def structure(value: Any, kind: Any, path: str = "") -> Any:
    """``value`` as a ``kind``; ``ConfigError`` naming every wrong value under ``path``."""
    try:
        return converter().structure(value, kind)
    except Exception as exc:
        if isinstance(exc, ConfigError | ClassValidationError | IterableValidationError
                      | ForbiddenExtraKeysError | TypeError | ValueError | KeyError):
            errors = errors_of(exc, path)
            raise ConfigError(message(errors), errors) from None
        raise


def unstructure(value: Any) -> Any:
    """``value`` as plain data a file, JSON or a ROS parameter holds (arrays as lists, enums as
    their values, attrs instances as mappings)."""
    return converter().unstructure(value)


def field_types(cls: type) -> dict[str, Any]:
    """The resolved type of every field of the attrs class ``cls``; ``TypeError`` when an
    annotation names what its module does not define."""
    try:
        attrs.resolve_types(cls)
    except NameError as exc:
        raise TypeError(f"config class {cls.__qualname__}: its field types cannot be resolved ({exc}); "
                        "define the types its annotations name at module level") from None
    return {field.name: field.type if field.type is not None else Any for field in attrs.fields(cls)}
