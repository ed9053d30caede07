import glob
import os

from setuptools import find_packages, setup

package_name = "parkact_common"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        # the workspace's parameter files and scenarios, for installs without the source tree
        *[
            (os.path.join("share", package_name, os.path.dirname(os.path.relpath(f, "../.."))), [f])
            for f in sorted(glob.glob("../../config/**/*.yaml", recursive=True))
        ],
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="parkact developers",
    maintainer_email="dev@parkact.invalid",
    description="Shared plumbing of parkact: parameter files, gear codes, QoS and test-domain helpers.",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
