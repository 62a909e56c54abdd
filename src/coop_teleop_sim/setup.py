from setuptools import find_packages, setup

PACKAGE = 'coop_teleop_sim'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'pybullet', 'pin'],
    zip_safe=True,
    maintainer='coop_teleop maintainers',
    maintainer_email='maintainers@coop-teleop.org',
    description='PyBullet plant, grasp/object contact model and plant node.',
    license='Apache-2.0',
    entry_points={'console_scripts': ['plant_node = coop_teleop_sim.plant_node:main']},
)
