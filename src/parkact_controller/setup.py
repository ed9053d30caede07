from setuptools import find_packages, setup

package_name = "parkact_controller"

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
    description="PI position control, sequencing and safety supervisor of the park actuator (core without ROS) and its node.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["controller = parkact_controller.controller_node:main"]},
)
