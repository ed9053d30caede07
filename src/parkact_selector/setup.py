from setuptools import find_packages, setup

package_name = "parkact_selector"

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
    description="Driver gear-request validation and the Shift action server.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["selector = parkact_selector.selector_node:main",
                                      "can_bridge = parkact_selector.can_bridge:main"]},
)
