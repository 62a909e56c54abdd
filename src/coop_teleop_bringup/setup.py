import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'coop_teleop_bringup'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ]
    + [(os.path.join('share', PACKAGE, os.path.dirname(f)), [f])
       for f in glob.glob('config/**/*.yaml', recursive=True)]
    + [(os.path.join('share', PACKAGE, 'launch'), glob.glob('launch/*.launch.py'))],
    install_requires=['setuptools', 'numpy', 'pyyaml', 'matplotlib', 'rosbags'],
    zip_safe=True,
    maintainer='coop_teleop maintainers',
    maintainer_email='maintainers@coop-teleop.org',
    description='Scenario runner, recorder, plots and launch files for coop_teleop.',
    license='Apache-2.0',
    entry_points={'console_scripts': ['coop-teleop = coop_teleop_bringup.cli:console_main']},
)
