"""ros2 launch eco_bringup eco_test.launch.py card:=CARD [set:="key=value ..."] [run_dir:=DIR]

Starts the node set of a test card (the same command lines eco-run uses: both come from
eco_bringup.card.node_set) on a full ROS 2 install. Unlike eco-run it does not supervise
the test: it starts the graph, and when any process ends (or on Ctrl-C) launch shuts all
down; the recorder finalises run.mcap on SIGINT. Evaluate with `eco-eval RUN_DIR`.
launch/launch_ros are imported inside the functions, so this file imports without them.
"""

STAGE_DELAY_S = 8.0


def _setup(context):
    from eco_bringup.launch_support import prepare, split_overrides
    from launch.actions import (
        EmitEvent,
        ExecuteProcess,
        LogInfo,
        RegisterEventHandler,
        TimerAction,
    )
    from launch.event_handlers import OnProcessExit
    from launch.events import Shutdown
    from launch.substitutions import LaunchConfiguration

    card = LaunchConfiguration('card').perform(context)
    overrides = split_overrides(LaunchConfiguration('set').perform(context))
    run_dir, specs = prepare(card, overrides, LaunchConfiguration('run_dir').perform(context))
    actions = [LogInfo(msg=f'eco_test: card {card}, run directory {run_dir}')]
    for spec in specs:
        process = ExecuteProcess(cmd=list(spec.argv), name=spec.name,
                                 additional_env=dict(spec.env), output='screen',
                                 sigterm_timeout='10', sigkill_timeout='15')
        # eco-run starts stage 1 (the ECU sim, the vehicle) once the rest is up and
        # discovered; launch has no readiness check, so it waits a fixed time instead.
        actions.append(process if spec.start_stage == 0 else
                       TimerAction(period=STAGE_DELAY_S, actions=[process]))
        actions.append(RegisterEventHandler(OnProcessExit(
            target_action=process,
            on_exit=[EmitEvent(event=Shutdown(reason=f'{spec.name} exited'))])))
    return actions


def generate_launch_description():
    from eco_bringup.launch_support import default_card
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    return LaunchDescription([
        DeclareLaunchArgument('card', default_value=default_card(),
                              description='test card (YAML)'),
        DeclareLaunchArgument('set', default_value='',
                              description='card overrides, "key.path=value ..."'),
        DeclareLaunchArgument('run_dir', default_value='',
                              description='run directory (default runs/<UTC>-<card>)'),
        OpaqueFunction(function=_setup),
    ])
