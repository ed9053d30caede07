from setuptools import find_packages, setup

package_name = "parkact_cli"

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
    description="The parkact command: one module per verb, each parsing, calling a library and formatting.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["parkact = parkact_cli.main:main"]},
)
