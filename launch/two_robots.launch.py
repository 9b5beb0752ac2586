"""Two robots side by side, robot1 and robot2, each a simulator and a controller.

    ros2 launch ssmr_stabilizer two_robots.launch.py                 # real time, forever
    ros2 launch ssmr_stabilizer two_robots.launch.py duration:=20.0 record:=runs/two

They share the ``odom`` frame (the simulator's world) with the bodies ``robot1/base_link``
and ``robot2/base_link`` on ``/tf``, so one RViz2 or Foxglove view (fixed frame ``odom``)
shows both; robot2 starts and ends ``spacing`` m beside robot1. Neither publishes the
global ``/clock`` (two clocks would fight): the recordings (``record``/robot1,
``record``/robot2) are on the wall clock, and ``ssmr_bag`` reads them on the odometry
stamps. The launch ends when both simulators have ended.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration

from ssmr_launch.actions import Robot, port, robot_actions, shutdown_when_all_exit, truthy

ARGUMENTS = (
    ("config", "minitracker.yaml", "parameter file of all four nodes (see stabilize.launch.py)"),
    ("lockstep", "false", "true: each simulator waits for its commands (each robot then runs"
     " at its own pace); false: real time"),
    ("duration", "0.0", "sim seconds to run, then the launch ends (0: until Ctrl-C)"),
    ("record", "", "directory for the two bags, record/robot1 and record/robot2 (empty: none)"),
    ("spacing", "1.0", "robot2's start and goal are this far beside robot1's, in +X (m)"),
    ("foxglove", "0", "live views (Foxglove WebSocket protocol): robot1 on this port, robot2"
     " on the next; 0: off"),
)


def _launch(context):
    arg = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    dx = float(arg["spacing"])
    actions, sims = [], []
    for k, name in enumerate(("robot1", "robot2")):
        # The config's start (0, 1, 0) and goal (0, 0, 0), moved by k * spacing.
        robot = Robot(namespace=name, config=arg["config"],
                      lockstep=truthy(arg["lockstep"], "lockstep"),
                      duration=float(arg["duration"]),
                      record=f"{arg['record'].rstrip('/')}/{name}" if arg["record"] else "",
                      initial_pose=[k * dx, 1.0, 0.0], goal=[k * dx, 0.0, 0.0],
                      base_frame=f"{name}/base_link", publish_clock=False,
                      foxglove=port(arg["foxglove"]) + k if port(arg["foxglove"]) else 0)
        more, sim = robot_actions(robot)
        actions += more
        sims.append(sim)
    return actions + shutdown_when_all_exit(sims)


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, default, text in ARGUMENTS] + [OpaqueFunction(function=_launch)])
