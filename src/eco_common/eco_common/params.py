"""Declare node parameters from one table, with descriptors, ranges and validation.

Every node lists its parameters as ParamSpec rows. `declare_all` declares each with a
ParameterDescriptor (description, range, read_only), checks the start-up values and
installs a callback that rejects invalid runtime changes with a reason.

ParamSpec is the one parameter spec type: node parameters and planner plugin parameters
(a plugin's `parameters`, declared as '<plugin>.<name>') alike. Each node's
config/<file>.yaml is generated from its specs (`eco-params --write`), so a default is
written once, in the spec. The module imports ROS only inside `descriptor` and
`declare_all`: ParamSpec and `resolve_values` stay ROS-free, so the planner plugins (whose
API is ROS-free) and the lockstep simulator use them without rclpy.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

_TYPE_NAMES = {bool: 'a boolean', int: 'an integer', float: 'a number', str: 'a string',
               list: 'a list'}


def like_default(value: Any, default: Any) -> tuple[Any, str | None]:
    """(value as the parameter's type, None) or (None, why not). A ROS parameter keeps the
    type of its declaration, so a YAML 500 for a double would stop the node at start; an
    integer is taken as that number, anything else of another type is refused here."""
    if default is None:
        return value, None          # no defaults to compare with (package not built yet)
    kind = type(default)
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value), None
    if kind is list and isinstance(value, (list, tuple)):
        return list(value), None
    if type(value) is kind:
        return value, None
    return None, f'must be {_TYPE_NAMES.get(kind, kind.__name__)}, like its default {default!r}'


class ParameterError(ValueError):
    """A parameter value is invalid; the message names the parameter and the reason."""


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: Any
    description: str
    min: float | None = None
    max: float | None = None
    read_only: bool = False
    choices: tuple[str, ...] | None = None
    check: Callable[[Any], str | None] | None = None  # returns a reason when invalid

    def descriptor(self):
        """The rcl_interfaces ParameterDescriptor: description, range, read_only, choices."""
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
        desc = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.choices:
            desc.additional_constraints = 'one of: ' + ', '.join(self.choices)
        if self.min is not None and self.max is not None:
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                desc.integer_range = [IntegerRange(
                    from_value=int(self.min), to_value=int(self.max), step=0)]
            elif isinstance(self.default, float):
                desc.floating_point_range = [FloatingPointRange(
                    from_value=float(self.min), to_value=float(self.max), step=0.0)]
        return desc

    def coerce(self, value: Any) -> tuple[Any, str | None]:
        """(value as declared, None), or (None, why not): its type, then `problem`."""
        typed, problem = like_default(value, self.default)
        if problem is None:
            problem = self.problem(typed)
        return (None, problem) if problem else (typed, None)

    def problem(self, value: Any) -> str | None:
        """Why `value` is not acceptable, or None."""
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if value != value:
                return 'is NaN'
            if self.min is not None and value < self.min:
                return f'{value} is below the minimum {self.min}'
            if self.max is not None and value > self.max:
                return f'{value} is above the maximum {self.max}'
        if self.choices and value not in self.choices:
            return f'{value!r} is not one of {", ".join(self.choices)}'
        if self.check:
            return self.check(value)
        return None


def _range_reason(spec: ParamSpec, err: Exception) -> str:
    text = str(err)
    marker = 'Invalid parameter value ('
    if marker in text:
        raw = text.split(marker, 1)[1].split(')', 1)[0]
        try:
            reason = spec.problem(type(spec.default)(raw))
            if reason:
                return reason
        except (TypeError, ValueError):
            pass
    return f'outside [{spec.min}, {spec.max}] ({text})'


def declare_all(node, specs: Iterable[ParamSpec], prefix: str = '') -> dict[str, Any]:
    """Declare every spec on `node` and return the validated values by name.

    Raises ParameterError, naming every invalid parameter, when a start-up value is bad.
    Later `ros2 param set` calls are checked by the same rules and refused with the reason.
    """
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    specs = list(specs)
    by_name = {prefix + s.name: s for s in specs}
    values: dict[str, Any] = {}
    problems: list[str] = []
    for full, spec in by_name.items():
        try:
            param = node.declare_parameter(full, spec.default, spec.descriptor())
        except InvalidParameterValueException as err:
            # rclpy enforces the descriptor's range itself; its message carries the value.
            problems.append(f'{full}: {_range_reason(spec, err)}')
            continue
        except InvalidParameterTypeException as err:
            problems.append(f'{full}: wrong type ({err})')
            continue
        value = param.value
        reason = spec.problem(value)
        if reason:
            problems.append(f'{full}: {reason}')
        values[spec.name] = value
    if problems:
        raise ParameterError('invalid parameters: ' + '; '.join(problems))

    def on_set(params) -> SetParametersResult:
        for p in params:
            spec = by_name.get(p.name)
            if spec is None:
                continue
            reason = spec.problem(p.value)
            if reason:
                return SetParametersResult(successful=False, reason=f'{p.name}: {reason}')
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


def resolve_values(specs: Iterable[ParamSpec], values: dict[str, Any] | None = None,
                   prefix: str = '') -> dict[str, Any]:
    """The ROS-free analogue of declare_all: spec defaults overlaid with `values`.

    `values` holds full names (prefix + name); the result is keyed by spec name. An unknown
    name or an invalid value raises ParameterError naming each problem, as a node would
    refuse them at start-up. The lockstep simulator builds its cores through this.
    """
    specs = list(specs)
    given = dict(values or {})
    out: dict[str, Any] = {}
    problems: list[str] = []
    for spec in specs:
        full = prefix + spec.name
        value = given.pop(full, spec.default)
        reason = spec.problem(value)
        if reason:
            problems.append(f'{full}: {reason}')
        out[spec.name] = value
    problems.extend(f'{name}: not a declared parameter' for name in sorted(given))
    if problems:
        raise ParameterError('invalid parameters: ' + '; '.join(problems))
    return out
