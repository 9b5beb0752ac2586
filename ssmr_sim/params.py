"""Parameters of the simulator (plant and node), validated into a typed object."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ssmr_common.params import Param, Spec, check_fields, from_spec

from .dynamic import DriveParams
from .model import RobotParams

_POS = dict(lo=0.0, lo_open=True)
# Rates (Hz): below 1 Hz a period (and with it the number of plant steps or wheel-loop
# sub-steps it takes) grows without bound; a 1e-9 Hz odometry rate hung the simulator.
_RATE = dict(lo=1.0, hi=1e6)
# Sizes (m) and masses (kg, kg m^2) from 1 mm and 1 g up: with a 1e-242 kg m^2 inertia the
# dynamic plant's contact matrix overflowed to NaN.
_SIZE = dict(lo=1e-3, hi=10.0)

#: Every parameter of the ``ssmr_sim`` node (the offline runner reads the same).
SIM_SPEC = Spec([
    Param("initial_pose", [0.0, 0.0, 0.0], "start pose [X, Y, theta] in odom (m, m, rad)",
          length=3, lo=-1e6, hi=1e6),
    Param("a", 0.039, "COM to rear axle (m)", **_SIZE),
    Param("b", 0.039, "COM to front axle (m)", **_SIZE),
    Param("mass", 1.0, "robot mass m (kg)", lo=1e-3, hi=1e4),
    Param("g", 9.81, "gravity (m/s^2)", **_POS, hi=100.0),
    Param("mu", [1.0, 1.0, 0.8, 0.8], "[mu1..mu4] lateral friction coefficients (4); wheels"
          " 1, 4 rear, 2, 3 front", length=4, lo=0.0, hi=10.0),
    Param("friction", "coulomb", "lateral friction law: 'coulomb' (exact, set-valued) or"
          " 'tanh' (the paper's tanh(k v) approximation)", choices=("coulomb", "tanh")),
    Param("tanh_slope", 1e6, "slope k of tanh(k v) for friction 'tanh' (s/m)", **_POS),
    Param("coulomb_step", "exact", "Coulomb integrator: 'exact' (event-driven) or 'moreau'"
          " (implicit step)", choices=("exact", "moreau")),
    Param("step_rate", 2000.0, "plant integration rate (Hz)", **_RATE),
    # The dynamic plant (5)-(7) behind a wheel velocity loop (ssmr_sim/dynamic.py).
    Param("model", "kinematic", "plant: 'kinematic' (velocities applied at once, (19), (12)) or"
          " 'dynamic' (the full model (5)-(7) with a PI wheel velocity loop)",
          choices=("kinematic", "dynamic")),
    Param("inertia", 0.00375, "dynamic: moment of inertia I about the COM (kg m^2)",
          lo=1e-9, hi=1e4),
    Param("half_track", 0.065, "dynamic: c, half the distance between the left and right"
          " wheels (m)", **_SIZE),
    Param("wheel_radius", 0.025, "dynamic: wheel radius r (m)", **_SIZE),
    Param("torque_max", 0.1, "dynamic: torque limit of each side, |tau_L|, |tau_R| (N m)", **_POS,
          hi=1e4),
    Param("wheel_kp", 0.05, "dynamic: PI gain of the wheel velocity loop (N m per rad/s)",
          lo=0.0, hi=1e4),
    Param("wheel_ki", 2.0, "dynamic: integral gain of the wheel velocity loop (N m per rad)",
          lo=0.0, hi=1e6),
    # A real driver's conditions (ssmr_sim/driver.py); all off by default.
    Param("odom_rate", 2000.0, "odometry rate (Hz), the controller runs on each message; its"
          " period is a whole number of plant steps", **_RATE),
    Param("odometry_source", "ground_truth", "'ground_truth' or 'encoders' (dead-reckoning of"
          " the wheel speeds as a unicycle: blind to the lateral slip v_y)",
          choices=("ground_truth", "encoders")),
    Param("odom_noise_position", 0.0, "std dev of the Gaussian noise on X, Y (m)", lo=0.0, hi=10.0),
    Param("odom_noise_heading", 0.0, "std dev of the noise on theta (rad)", lo=0.0, hi=10.0),
    Param("odom_noise_linear", 0.0, "std dev of the noise on v_x, v_y (m/s)", lo=0.0, hi=10.0),
    Param("odom_noise_angular", 0.0, "std dev of the noise on omega (rad/s)", lo=0.0, hi=100.0),
    Param("seed", 0, "seed of the odometry noise (same seed, same run)", lo=0, hi=2**31 - 1),
    Param("cmd_delay", 0.0, "transport delay of the commands to the robot (s)", lo=0.0, hi=1.0),
    Param("odom_delay", 0.0, "transport delay of the odometry (s); the stamp is the"
          " measurement time", lo=0.0, hi=1.0),
    Param("linear_max_velocity", 0.0, "|v_x| limit of the driver (m/s), 0 = none", lo=0.0),
    Param("linear_max_acceleration", 0.0, "|dv_x/dt| limit of the driver (m/s^2), 0 = none",
          lo=0.0),
    Param("angular_max_velocity", 0.0, "|omega| limit of the driver (rad/s), 0 = none", lo=0.0),
    Param("angular_max_acceleration", 0.0, "|domega/dt| limit of the driver (rad/s^2), 0 = none",
          lo=0.0),
    # Node-level parameters (the shell): ignored by the pure core.
    Param("cmd_timeout", 0.5, "stop the robot when no command came for this long (s)", **_POS),
    Param("real_time_factor", 1.0, "sim time per wall time in real-time mode", **_POS, hi=1e3),
    Param("lockstep", False, "wait for the command answering each odometry before stepping",
          read_only=True),
    Param("wait_subscribers", 1, "the run (lock-step or real time) starts once odom has this"
          " many subscribers (controller, recorders, ...), waiting at most 30 s", lo=0, hi=100,
          read_only=True),
    Param("wait_recorder", "", "also wait (at most 30 s) for this recorder node (a name in"
          " our namespace, e.g. ssmr_record, or /ns/name): until the graph lists its"
          " subscription to odom and every reader the graph lists on each topic it takes from"
          " us has matched our publisher, so the bag has the run from t = 0 whatever other"
          " readers are there; empty: none", read_only=True),
    Param("lockstep_timeout", 1.0, "longest wait for a command in lock-step (wall s)", **_POS),
    Param("stamped", False, "take geometry_msgs/TwistStamped instead of Twist on cmd_vel",
          read_only=True),
    Param("duration", 0.0, "sim seconds to run, then exit; 0 = forever", lo=0.0),
    Param("odom_frame", "odom", "frame of the published pose", read_only=True),
    Param("base_frame", "base_link", "child frame of the odometry", read_only=True),
    Param("publish_clock", True, "publish /clock (sim time) for use_sim_time; when not given,"
          " true in the root namespace and false under one (two simulators must not both"
          " drive the global /clock)", read_only=True),
    Param("publish_tf", True, "publish odom_frame -> base_frame on /tf (tf2_msgs/TFMessage)",
          read_only=True),
    Param("tf_rate", 100.0, "at most this many /tf messages per sim second, one per"
          " odometry message at or below odom_rate (Hz)", **_POS),
    Param("foxglove_port", 0, "serve a live view over the Foxglove WebSocket protocol on this"
          " port (foxglove-sdk; no ROS topics, so it can run beside a foxglove_bridge, whose"
          " default is 8765; e.g. 8766), 0 = off", lo=0, hi=65535, read_only=True),
    Param("marker_rate", 10.0, "markers (footprint, heading, trail) per sim second on"
          " 'markers' (visualization_msgs/MarkerArray), 0 = none (Hz)", lo=0.0),
])


@dataclass(frozen=True)
class SimParams:
    """Typed parameters of the plant (the part the pure core needs)."""

    initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    a: float = 0.039
    b: float = 0.039
    mass: float = 1.0
    g: float = 9.81
    mu: tuple[float, float, float, float] = (1.0, 1.0, 0.8, 0.8)
    friction: str = "coulomb"
    tanh_slope: float = 1e6
    coulomb_step: str = "exact"
    step_rate: float = 2000.0
    model: str = "kinematic"
    inertia: float = 0.00375
    half_track: float = 0.065
    wheel_radius: float = 0.025
    torque_max: float = 0.1
    wheel_kp: float = 0.05
    wheel_ki: float = 2.0
    odom_rate: float = 2000.0
    odometry_source: str = "ground_truth"
    odom_noise_position: float = 0.0
    odom_noise_heading: float = 0.0
    odom_noise_linear: float = 0.0
    odom_noise_angular: float = 0.0
    seed: int = 0
    cmd_delay: float = 0.0
    odom_delay: float = 0.0
    linear_max_velocity: float = 0.0
    linear_max_acceleration: float = 0.0
    angular_max_velocity: float = 0.0
    angular_max_acceleration: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, SIM_SPEC)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], *, strict: bool = True) -> SimParams:
        return from_spec(cls, SIM_SPEC, values, strict)

    @property
    def robot(self) -> RobotParams:
        return RobotParams(a=self.a, b=self.b, mass=self.mass, g=self.g, mu=self.mu)

    @property
    def drive(self) -> DriveParams:
        """Inertia, geometry and motor driver of the dynamic plant."""
        return DriveParams(inertia=self.inertia, half_track=self.half_track,
                           wheel_radius=self.wheel_radius, torque_max=self.torque_max,
                           wheel_kp=self.wheel_kp, wheel_ki=self.wheel_ki)
