"""Setup for the ament_python package ``node_runtime``."""

from glob import glob

from setuptools import find_packages, setup

package_name = "node_runtime"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools", "heli_contract"],
    zip_safe=True,
    maintainer="EPSAC helicopter maintainers",
    maintainer_email="maintainers@epsac-heli.invalid",
    description=(
        "The node runtime seam: rclpy where ROS 2 is installed, an rmw_zenoh-compatible "
        "embedded runtime over Zenoh where it is not."
    ),
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "zenoh_router = node_runtime.router:main",
            "ros2z = node_runtime.cli:main",
            "talker = node_runtime.demo:talker_main",
            "listener = node_runtime.demo:listener_main",
            "talker_listener = node_runtime.demo:talker_listener_main",
            "latched_talker = node_runtime.demo:latched_talker_main",
            "param_demo = node_runtime.demo:param_demo_main",
            "sim_clock = node_runtime.demo:sim_clock_main",
            "sim_timer = node_runtime.demo:sim_timer_main",
            "add_two_ints_server = node_runtime.demo:add_two_ints_main",
        ],
    },
)
