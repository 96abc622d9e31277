from glob import glob

from setuptools import find_packages, setup

package_name = "gaze_controller"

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
            "gaze_arbiter = gaze_controller.entry:gaze_arbiter",
        ],
        # the built-in gaze strategies, as any plugin registers its own
        # (gaze_common.strategy_registry; docs/strategies.md); this order is fig3's
        "gaze_allocation.strategies": [
            "reward = gaze_controller.strategies.reward:RewardBasedStrategy",
            "random = gaze_controller.strategies.random:RandomStrategy",
            "round_robin = gaze_controller.strategies.round_robin:RoundRobinStrategy",
            "reward_timed = gaze_controller.strategies.reward_timed:TimedRewardStrategy",
            "unc = gaze_controller.strategies.unc:UncStrategy",
            "ru = gaze_controller.strategies.ru:RUStrategy",
        ],
    },
)
