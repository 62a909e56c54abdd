from setuptools import find_packages, setup

PACKAGE = 'coop_teleop_master'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy'],
    zip_safe=True,
    maintainer='coop_teleop maintainers',
    maintainer_email='maintainers@coop-teleop.org',
    description='Haptic master side: operator models, virtual plane, master node with energy tank.',
    license='Apache-2.0',
    entry_points={'console_scripts': ['master_node = coop_teleop_master.master_node:main',
                                    'coop-teleop-keyboard = coop_teleop_master.keyboard_node:main']},
)
