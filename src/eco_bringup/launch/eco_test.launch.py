"""ros2 launch eco_bringup eco_test.launch.py card:=CARD [set:="key=value ..."] [run_dir:=DIR]

Runs one whole test of a card, as eco-run does, on a full ROS 2 install: the same node
set (eco_bringup.nodeset.node_set, eco-monitor included), the ECU sim started when the
monitor finds the graph ready, the monitor's verdict (exit point, time limit, red-light
check, the safe stop after a fault), the ordered stop with the recorder last, then the
bag check and eco-eval (eco_bringup.run_cli.finish_run). `ros2 launch` ends by itself and
exits 0 when the test passed, non-zero otherwise; the exact eco-run exit code and cause
are in <run_dir>/eco-run.json. A card error is reported before anything is created.
launch is imported inside the functions, so this file imports without it.
"""


def _setup(context):
    from eco_bringup.launch_support import LaunchRun, split_overrides
    from launch.actions import LogInfo
    from launch.substitutions import LaunchConfiguration

    card = LaunchConfiguration('card').perform(context)
    overrides = split_overrides(LaunchConfiguration('set').perform(context))
    run = LaunchRun.create(card, overrides, LaunchConfiguration('run_dir').perform(context))
    return [LogInfo(msg=f'eco_test: card {card}, run directory {run.run_dir}'), *run.actions()]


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
