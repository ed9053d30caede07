from setuptools import find_packages, setup

package_name = "parkact_bringup"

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
    description="The stack launcher (managed nodes), scenario runner over DDS, fault matrix and soak over DDS, two-host deployment, stack benchmarks.",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
