"""Setup for the ament_python package ``heli_nodes``."""

from setuptools import find_packages, setup

package_name = "heli_nodes"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "heli_contract", "node_runtime"],
    zip_safe=True,
    maintainer="EPSAC helicopter maintainers",
    maintainer_email="maintainers@epsac-heli.invalid",
    description=(
        "What the helicopter graph's nodes share: the contract's messages to and from "
        "arrays, sample stamps, QoS profiles, and the node binding of the controller "
        "interface."
    ),
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [],
    },
)
