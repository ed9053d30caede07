from setuptools import find_packages, setup

package_name = "parkact_sim"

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
    description="The closed loop of the plant and controller cores without ROS: scenarios, the metrics, tuning, the fault judge, core benchmarks.",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
