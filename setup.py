"""ament_python package ssmr_stabilizer: `colcon build` on ROS 2 Jazzy, or `pip install`."""

from glob import glob

from setuptools import setup

package_name = "ssmr_stabilizer"

setup(
    name=package_name,
    version="0.1.0",
    packages=["ssmr_common", "ssmr_ros", "ssmr_control", "ssmr_sim", "ssmr_study", "ssmr_bag",
              "ssmr_launch", "ssmr_live"],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        # viewer layouts: Foxglove (the live view's channels) and RViz2 (the ROS topics)
        ("share/" + package_name + "/foxglove", glob("foxglove/*.json")),
        ("share/" + package_name + "/rviz", glob("rviz/*.rviz")),
    ],
    # ROS dependencies come from package.xml (rosdep) or the ros-jazzy-* wheels; pip must
    # not resolve them (PyPI's "launch" and friends are unrelated projects).
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ssmr_stabilizer maintainers",
    maintainer_email="ssmr-stabilizer@example.com",
    description="Oscillator stabilizer and simulator for a skid-steering mobile robot",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "ssmr_experiment = ssmr_study.experiment_cli:main",
            "ssmr_tune = ssmr_study.tune:main",
            "ssmr_sim = ssmr_sim.sim_node:main",
            "ssmr_controller = ssmr_control.controller_node:main",
            "ssmr_demo = ssmr_launch.demo:main",
            "ssmr_record = ssmr_bag.recorder:main",
            "ssmr_bag = ssmr_bag.cli:main",
        ],
    },
)
