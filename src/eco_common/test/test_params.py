import pytest
import rclpy
from eco_common.params import ParameterError, ParamSpec, declare_all
from rclpy.parameter import Parameter

SPECS = [
    ParamSpec('rate_hz', 50.0, 'control rate', min=1.0, max=200.0),
    ParamSpec('mode', 'fast', 'operating mode', choices=('fast', 'safe')),
    ParamSpec('count', 3, 'retries', min=0, max=10, read_only=True),
    ParamSpec('name', 'x', 'label', check=lambda v: None if v else 'must not be empty'),
]


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)


def make_node(ctx, overrides=()):
    return rclpy.create_node('params_test', context=ctx, parameter_overrides=list(overrides))


def test_declares_with_descriptors_and_returns_values(context):
    node = make_node(context)
    values = declare_all(node, SPECS)
    assert values == {'rate_hz': 50.0, 'mode': 'fast', 'count': 3, 'name': 'x'}
    desc = node.describe_parameter('rate_hz')
    assert desc.description == 'control rate'
    assert desc.floating_point_range[0].from_value == 1.0
    assert node.describe_parameter('count').read_only
    assert node.describe_parameter('count').integer_range[0].to_value == 10
    node.destroy_node()


def test_invalid_startup_values_are_named_with_reasons(context):
    node = make_node(context, [Parameter('mode', value='turbo'), Parameter('name', value='')])
    with pytest.raises(ParameterError) as err:
        declare_all(node, SPECS)
    assert "mode: 'turbo' is not one of fast, safe" in str(err.value)
    assert 'name: must not be empty' in str(err.value)
    node.destroy_node()


def test_runtime_changes_are_checked_by_the_same_rules(context):
    node = make_node(context)
    declare_all(node, SPECS)
    result = node.set_parameters([Parameter('mode', value='turbo')])[0]
    assert not result.successful and 'not one of' in result.reason
    assert node.get_parameter('mode').value == 'fast'
    assert node.set_parameters([Parameter('mode', value='safe')])[0].successful
    node.destroy_node()


def test_problem_reports_nan_and_bounds():
    spec = SPECS[0]
    assert spec.problem(float('nan')) == 'is NaN'
    assert 'below the minimum' in spec.problem(0.5)
    assert 'above the maximum' in spec.problem(500.0)
    assert spec.problem(100.0) is None
