"""ament_python package ssmr_stabilizer: `colcon build` on ROS 2 Jazzy, or `pip install`."""

import os
from glob import glob

from setuptools import setup

package_name = "ssmr_stabilizer"

# The pure cores and the offline loop, compiled to C extensions by mypyc when SSMR_MYPYC=1
# (needs mypy, see requirements.txt): the same source, the same results to the bit, about
# twice the speed of the offline closed loop (bench/README.md). Unset, the package is plain
# Python, which is what colcon builds on a ROS install without mypy.
MYPYC_MODULES = [
    "ssmr_common/angles.py",
    "ssmr_control/oscillator.py",
    "ssmr_control/sampled.py",
    "ssmr_control/stabilizer.py",
    "ssmr_control/transform.py",
    "ssmr_sim/driver.py",
    "ssmr_sim/dynamic.py",
    "ssmr_sim/friction.py",
    "ssmr_sim/model.py",
    "ssmr_sim/plant.py",
    "ssmr_tools/closed_loop.py",
]
ext_modules = []
if os.environ.get("SSMR_MYPYC") == "1":
    from mypyc.build import mypycify

    # Only the compiled modules must type-check; what they import is checked silently.
    ext_modules = mypycify(["--follow-imports=silent", *MYPYC_MODULES], opt_level="3",
                           target_dir="build/mypyc-c")

setup(
    name=package_name,
    version="0.1.0",
    packages=["ssmr_common", "ssmr_control", "ssmr_sim", "ssmr_tools"],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    # ROS dependencies come from package.xml (rosdep) or the ros-jazzy-* wheels; pip must
    # not resolve them (PyPI's "launch" and friends are unrelated projects).
    install_requires=["setuptools"],
    ext_modules=ext_modules,
    zip_safe=not ext_modules,
    maintainer="ssmr_stabilizer maintainers",
    maintainer_email="ssmr-stabilizer@example.com",
    description="Oscillator stabilizer and simulator for a skid-steering mobile robot",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "ssmr_experiment = ssmr_tools.experiment:main",
            "ssmr_sim = ssmr_sim.sim_node:main",
            "ssmr_controller = ssmr_control.controller_node:main",
            "ssmr_demo = ssmr_tools.demo:main",
            "ssmr_record = ssmr_tools.recorder:main",
            "ssmr_bag = ssmr_tools.bag:main",
        ],
    },
)
