"""Setup for the ament_python package ``experiments``."""

from glob import glob

from setuptools import find_packages, setup

package_name = "experiments"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/config/scenarios", glob("config/scenarios/*.yaml")),
    ],
    install_requires=[
        "setuptools", "heli_contract", "heli_nodes", "heli_sim", "epsac_controller",
        "lqr_controller", "node_runtime",
    ],
    zip_safe=True,
    maintainer="EPSAC helicopter maintainers",
    maintainer_email="maintainers@epsac-heli.invalid",
    description=(
        "Scenarios, deterministic runs recorded to rosbag2/MCAP, metrics, figures and the"
        " paper reproduction."
    ),
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "heli-experiments = experiments.cli:main",
            "scenario_node = experiments.scenario_node:main",
            "recorder_node = experiments.recorder_node:main",
            "bag_player = experiments.bag_player:main",
            "heli_loop = experiments.heli_loop:main",
        ],
    },
)
