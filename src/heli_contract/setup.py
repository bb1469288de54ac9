"""Setup for the ament_python package ``heli_contract``."""

from setuptools import find_packages, setup

package_name = "heli_contract"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="EPSAC helicopter maintainers",
    maintainer_email="maintainers@epsac-heli.invalid",
    description=(
        "The graph contract (topics, message types, units, QoS, diagnostics encoding), the "
        "controller interface, the paper's printed constants and the shared value checks; "
        "no middleware."
    ),
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [],
    },
)
