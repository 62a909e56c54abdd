from setuptools import find_packages, setup

PACKAGE = 'coop_teleop_description'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'pyyaml'],
    zip_safe=True,
    maintainer='coop_teleop maintainers',
    maintainer_email='maintainers@coop-teleop.org',
    description='Robot descriptions for coop_teleop: DH tables from YAML and URDF generated from them (one file for PyBullet and Pinocchio).',
    license='Apache-2.0',
    entry_points={'console_scripts': []},
)
