from setuptools import find_packages, setup

PACKAGE = 'coop_teleop_hardware'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'robotraconteur', 'RobotRaconteurCompanion'],
    zip_safe=True,
    maintainer='coop_teleop maintainers',
    maintainer_email='maintainers@coop-teleop.org',
    description='Robot Raconteur hardware bridge (500 Hz loop in its own process) and a loopback test robot.',
    license='Apache-2.0',
    # the test robot is not a node of the graph: python -m coop_teleop_hardware.rr_test_robot
    entry_points={'console_scripts': ['rr_bridge_node = coop_teleop_hardware.rr_bridge_node:main']},
)
