from setuptools import find_packages, setup

package_name = "parkact_bag"

setup(
    name=package_name,
    version="0.2.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="parkact developers",
    maintainer_email="dev@parkact.invalid",
    description="rosbag2-compatible MCAP: schema, writer, reader with recovery, recorder node, player node, report.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["recorder = parkact_bag.recorder_node:main", "player = parkact_bag.player_node:main",
                                      "foxglove_bridge = parkact_bag.foxglove_bridge:main"]},
)
