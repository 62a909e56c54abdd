from setuptools import find_packages, setup

PACKAGE = 'coop_teleop_slave'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'pin'],
    zip_safe=True,
    maintainer='coop_teleop maintainers',
    maintainer_email='maintainers@coop-teleop.org',
    description='Adaptive cooperative slave control (thesis ch. 3), arm controller node and shared slave tank node.',
    license='Apache-2.0',
    entry_points={'console_scripts': ['arm_controller_node = coop_teleop_slave.arm_controller_node:main', 'slave_tank_node = coop_teleop_slave.slave_tank_node:main']},
)
