"""Setup for the ament_python package ``epsac_controller``."""

from glob import glob

from setuptools import find_packages, setup

package_name = "epsac_controller"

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
        "MIMO EPSAC predictive control (solidary / selfish, clipping / constrained QP "
        "with OSQP)."
    ),
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "epsac_node = epsac_controller.node:main",
        ],
    },
)
