"""Setup for the ament_python package ``heli_sim``."""

from glob import glob

from setuptools import find_packages, setup

package_name = "heli_sim"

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
        "Nonlinear 2-DOF helicopter plant (paper eqs 13-14, Table I): model, trim, "
        "linearisation and the simulator node."
    ),
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "heli_model = heli_sim.cli:main",
            "heli_sim_node = heli_sim.node:main",
        ],
    },
)
