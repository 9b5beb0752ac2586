"""One robot: the simulator and the controller, optionally the recorder, in one namespace.

    ros2 launch ssmr_stabilizer stabilize.launch.py                       # real time, forever
    ros2 launch ssmr_stabilizer stabilize.launch.py lockstep:=true duration:=10.0 \\
        config:=paper_gamma8.yaml record:=runs/g8                          # ends by itself
    ros2 launch ssmr_stabilizer stabilize.launch.py namespace:=robot1 record:=runs/r1
    ros2 launch ssmr_stabilizer stabilize.launch.py foxglove:=8766     # live view, port 8766
    ros2 launch ssmr_stabilizer stabilize.launch.py managed:=true autostart:=true rviz:=true

When the simulator ends (``duration`` > 0) the launch shuts down: the controller and the
recorder are stopped with SIGINT, the bag is finalized, and ``ros2 launch`` exits 0.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration

from ssmr_launch.actions import (
    Robot,
    number_list,
    port,
    robot_actions,
    rviz_actions,
    shutdown_when_all_exit,
    truthy,
)

ARGUMENTS = (
    ("config", "minitracker.yaml", "parameter file of both nodes: a path, or the name of one"
     " in share/ssmr_stabilizer/config (minitracker.yaml: real time, 50 Hz; paper_gamma8.yaml,"
     " paper_gamma40.yaml: the paper's 2 kHz cases, for lockstep:=true)"),
    ("namespace", "", "namespace of the nodes and their topics (e.g. robot1)"),
    ("lockstep", "false", "true: the simulator waits for each command (deterministic, as fast"
     " as the machine allows); false: real time"),
    ("duration", "0.0", "sim seconds to run, then the launch ends (0: until Ctrl-C)"),
    ("record", "", "bag directory to record into with ssmr_record (empty: no recording)"),
    ("use_sim_time", "false", "the controller (and the recorder) on the simulator's /clock"),
    ("initial_pose", "", "start pose [X, Y, theta] (empty: from the config)"),
    ("goal", "", "goal pose [X, Y, theta] (empty: from the config)"),
    ("base_frame", "", "body frame of odometry and /tf (empty: base_link)"),
    ("publish_clock", "", "the simulator publishes /clock: true or false (empty: true in the"
     " root namespace; also true when lockstep, use_sim_time or a sim-time recording needs"
     " it)"),
    ("managed", "false", "the controller as a lifecycle (managed) node: it commands only once"
     " configured and activated (ros2 lifecycle set, or a lifecycle manager)"),
    ("autostart", "false", "managed: configure and activate the controller at start"),
    ("foxglove", "0", "serve the live view (Foxglove WebSocket protocol, foxglove-sdk) on this"
     " port, e.g. 8766 (foxglove_bridge's default is 8765); 0: off"),
    ("rviz", "false", "start rviz2 with share/ssmr_stabilizer/rviz/stabilize.rviz (where rviz2"
     " is installed)"),
)


def _robot(context) -> Robot:
    arg = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    lockstep = truthy(arg["lockstep"], "lockstep")
    use_sim_time = truthy(arg["use_sim_time"], "use_sim_time")
    clock = arg["publish_clock"].strip()
    # One robot may drive /clock; it must when something runs on it.
    publish_clock = (truthy(clock, "publish_clock") if clock
                     else (True if lockstep or use_sim_time else None))
    return Robot(namespace=arg["namespace"], config=arg["config"], lockstep=lockstep,
                 duration=float(arg["duration"]), record=arg["record"],
                 use_sim_time=use_sim_time,
                 initial_pose=number_list(arg["initial_pose"], 3, "initial_pose"),
                 goal=number_list(arg["goal"], 3, "goal"), base_frame=arg["base_frame"],
                 publish_clock=publish_clock, managed=truthy(arg["managed"], "managed"),
                 autostart=truthy(arg["autostart"], "autostart"),
                 foxglove=port(arg["foxglove"]))


def _launch(context):
    actions, sim = robot_actions(_robot(context))
    if truthy(LaunchConfiguration("rviz").perform(context), "rviz"):
        actions += rviz_actions()
    return actions + shutdown_when_all_exit([sim])


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, default, text in ARGUMENTS] + [OpaqueFunction(function=_launch)])
