from setuptools import find_packages, setup

package_name = "parkact_ros"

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
    description="rclpy plumbing of the parkact nodes: QoS, the hot-path spin, the loop's wire format, service calls, diagnostics, parameters declared from the typed parameters, the managed nodes' main.",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
