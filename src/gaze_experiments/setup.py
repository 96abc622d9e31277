from glob import glob

from setuptools import find_packages, setup

package_name = "gaze_experiments"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    package_data={package_name: []},
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="gaze-allocation developers",
    maintainer_email="dev@gaze-allocation.invalid",
    description=open("package.xml").read().split("<description>")[1].split("</description>")[0],
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "run_trial = gaze_experiments.run_trial:main",
            "sweep = gaze_experiments.sweep:main",
            "fig3 = gaze_experiments.fig3.cli:main",
            "rerun_logger = gaze_experiments.entry:rerun_logger",
            "graph = gaze_experiments.entry:graph",
            "eye_hand = gaze_experiments.eye_hand:main",
            "bridge_check = gaze_experiments.bridge_check:main",
        ],
    },
)
