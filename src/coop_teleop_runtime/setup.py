from setuptools import find_packages, setup

PACKAGE = 'coop_teleop_runtime'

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
    description='Runtime helpers of the coop_teleop nodes: node start and clean exit, guarded subscriptions and rejection counting, liveliness watching, start-up readiness, run-time parameters, the lockstep tick manifests and the safe-state machine.',
    license='Apache-2.0',
    entry_points={'console_scripts': []},
)
