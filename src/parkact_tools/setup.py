from setuptools import find_packages, setup

package_name = "parkact_tools"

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
    maintainer="parkact developers",
    maintainer_email="dev@parkact.invalid",
    description="The parkact command: run, shift, fault, record, replay, report, bench.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["parkact = parkact_tools.cli:main", "recorder = parkact_tools.recorder_node:main"]},
)
