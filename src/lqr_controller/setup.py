"""Setup for the ament_python package ``lqr_controller``."""

from glob import glob

from setuptools import find_packages, setup

package_name = "lqr_controller"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools", "heli_contract", "heli_nodes", "node_runtime"],
    zip_safe=True,
    maintainer="EPSAC helicopter maintainers",
    maintainer_email="maintainers@epsac-heli.invalid",
    description=(
        "LQR with integral action for the 2-DOF helicopter, the paper's reference "
        "controller."
    ),
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "lqr_node = lqr_controller.node:main",
        ],
    },
)
