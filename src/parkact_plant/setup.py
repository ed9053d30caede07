from setuptools import find_packages, setup

package_name = "parkact_plant"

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
    description="Simulated park-actuator plant: physics core (no ROS) and its ROS 2 node.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["plant = parkact_plant.plant_node:main",
                                      "rig = parkact_plant.rig_node:main",
                                      "mcu_emulator = parkact_plant.mcu_emulator:main"]},
)
