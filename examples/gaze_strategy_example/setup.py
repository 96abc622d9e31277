from setuptools import find_packages, setup

package_name = "gaze_strategy_example"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="gaze-allocation developers",
    maintainer_email="dev@gaze-allocation.invalid",
    description="An example gaze strategy plugin: epsilon-greedy reward-based gaze (docs/strategies.md)",
    license="Apache-2.0",
    # The whole plugin mechanism: NAME = module:Class in the group gaze_allocation.strategies.
    # NAME is the strategy's value in trial conditions and the namespace of its parameters.
    entry_points={
        "gaze_allocation.strategies": [
            "epsilon_reward = gaze_strategy_example.epsilon_reward:EpsilonRewardStrategy",
        ],
    },
)
